"""Discrete MADDPG against hand computations: the straight-through Gumbel sample, the critic target on
the target policies' greedy actions, and the actor step on the others' current greedy actions."""
from __future__ import annotations

import pytest
import torch
from damac_toys import transitions
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.objectives import SoftUpdate

import torchrl_damac.objectives.maddpg as maddpg_module
from torchrl_damac.modules import make_actor, make_maddpg_critic
from torchrl_damac.objectives import MADDPGLoss, straight_through_gumbel

N, OBS_DIM, A = 3, 4, 5
OBS = ("agents", "observation")


class LinearCritic(nn.Module):
    """``Q_i = sum_{j, a} W[i, j, a] joint[i, j, a] + c[i] o_i[0]``: linear in the joint action."""

    def __init__(self):
        super().__init__()
        g = torch.Generator().manual_seed(3)
        self.W = nn.Parameter(torch.randn(N, N, A, generator=g))
        self.c = nn.Parameter(torch.randn(N, generator=g))

    def forward(self, obs, joint):
        joint = joint.reshape(*joint.shape[:-1], N, A)
        return ((self.W * joint).sum((-2, -1)) + self.c * obs[..., 0]).unsqueeze(-1)


class ObsLogits(nn.Module):
    """``logits = scale * o[..., :A]`` (the observation carries the logits)."""

    def __init__(self):
        super().__init__()
        self.scale = nn.Parameter(torch.tensor(1.0))

    def forward(self, obs):
        return self.scale * obs[..., :A]


def toy_loss(gamma=0.9, **kw):
    actor = TensorDictModule(ObsLogits(), in_keys=[OBS], out_keys=[("agents", "logits")])
    critic = TensorDictModule(LinearCritic(), in_keys=[OBS, ("agents", "joint_action")],
                              out_keys=[("agents", "state_action_value")])
    loss = MADDPGLoss(actor, critic, **kw)
    loss.make_value_estimator(gamma=gamma)
    SoftUpdate(loss, tau=0.01)
    return loss


def batch(B=6, seed=0, obs_dim=A):
    g = torch.Generator().manual_seed(seed)
    terminated = torch.zeros(B, 1, dtype=torch.bool)
    terminated[1] = True
    return transitions(torch.randn(B, N, obs_dim, generator=g), torch.randint(A, (B, N), generator=g),
                       torch.randn(B, N, obs_dim, generator=g), torch.randn(B, N, 1, generator=g), terminated)


def test_straight_through_sample_is_one_hot_with_a_softmax_gradient():
    torch.manual_seed(0)
    logits = torch.randn(1000, A, requires_grad=True)
    sample = straight_through_gumbel(logits)
    assert set(sample.detach().unique().tolist()) == {0.0, 1.0} and bool((sample.sum(-1) == 1).all())
    (sample * torch.arange(A)).sum().backward()
    assert logits.grad.abs().sum() > 0
    freq = sample.detach().mean(0)
    torch.testing.assert_close(freq, torch.softmax(logits.detach(), -1).mean(0), atol=0.05, rtol=0)


def test_critic_target_uses_the_target_policies_greedy_actions():
    loss, data = toy_loss(), batch()
    with torch.no_grad():  # make the targets differ from the current networks
        loss.target_qvalue_network_params["module", "W"].mul_(0.5)
        loss.target_actor_network_params["module", "scale"].fill_(-1.0)
    out, meta = loss.qvalue_loss(data)
    W_t, c_t = 0.5 * loss.qvalue_network.module.W.detach(), loss.qvalue_network.module.c.detach()
    next_obs = data["next", "agents", "observation"]
    greedy = torch.nn.functional.one_hot((-next_obs[..., :A]).argmax(-1), A).float()  # target scale -1
    next_q = torch.einsum("ija,bja->bi", W_t, greedy) + c_t * next_obs[..., 0]
    y = data["next", "agents", "reward"].squeeze(-1) + 0.9 * (~data["next", "terminated"]).float() * next_q
    torch.testing.assert_close(meta["target"].squeeze(-1), y)
    taken = torch.nn.functional.one_hot(data["agents", "action"], A).float()
    W, c = loss.qvalue_network.module.W.detach(), loss.qvalue_network.module.c.detach()
    q = torch.einsum("ija,bja->bi", W, taken) + c * data["agents", "observation"][..., 0]
    torch.testing.assert_close(out, (q - y).pow(2).sum(-1).mean(), rtol=1e-5, atol=1e-6)


def test_actor_step_uses_own_sample_and_the_others_current_greedy_actions(monkeypatch):
    """With the Gumbel noise replaced by a fixed draw, loss_actor and its gradient equal the hand
    computation: row i holds agent i's straight-through sample and the others' current greedy actions."""
    data = batch(B=8)
    noise = torch.distributions.Gumbel(0.0, 1.0).sample((8, N, A))

    def fixed_gumbel(logits, tau, hard):
        soft = torch.softmax((logits + noise) / tau, -1)
        hard_one_hot = torch.nn.functional.one_hot(soft.argmax(-1), A).to(soft.dtype)
        return hard_one_hot - soft.detach() + soft

    monkeypatch.setattr(maddpg_module.F, "gumbel_softmax", fixed_gumbel)
    loss = toy_loss(logits_reg_coeff=0.1)
    got, _ = loss.actor_loss(data)
    got.backward()
    scale = torch.tensor(1.0, requires_grad=True)
    logits = scale * data["agents", "observation"][..., :A]
    soft = torch.softmax(logits + noise, -1)
    sample = torch.nn.functional.one_hot(soft.argmax(-1), A).float() - soft.detach() + soft
    greedy = torch.nn.functional.one_hot(logits.detach().argmax(-1), A).float()
    W, c = loss.qvalue_network.module.W.detach(), loss.qvalue_network.module.c.detach()
    total = 0.0
    for i in range(N):
        joint = torch.stack([sample[:, j] if j == i else greedy[:, j] for j in range(N)], 1)  # [B, n, A]
        q_i = (W[i] * joint).sum((-2, -1)) + c[i] * data["agents", "observation"][:, i, 0]
        total = total + (-q_i + 0.1 * logits[:, i].pow(2).mean(-1)).mean()
    want = total / N
    want.backward()
    torch.testing.assert_close(got, want.detach())
    torch.testing.assert_close(loss.actor_network_params["module", "scale"].grad, scale.grad)


def test_each_loss_reaches_only_its_network():
    torch.manual_seed(0)
    actor = make_actor(N, OBS_DIM, num_cells=16).module[0]  # the logits module of the categorical actor
    loss = MADDPGLoss(actor, make_maddpg_critic(N, OBS_DIM, num_cells=16))
    loss.make_value_estimator(gamma=0.95)
    SoftUpdate(loss, tau=0.01)
    out = loss(batch(obs_dim=OBS_DIM))
    actor_p = list(loss.actor_network_params.values(True, True))
    critic_p = list(loss.qvalue_network_params.values(True, True))
    a = torch.autograd.grad(out["loss_actor"], actor_p + critic_p, allow_unused=True, retain_graph=True)
    c = torch.autograd.grad(out["loss_qvalue"], actor_p + critic_p, allow_unused=True)
    k = len(actor_p)
    assert all(g is not None and g.abs().sum() > 0 for g in a[:k]) and all(g is None for g in a[k:])
    assert all(g is None for g in c[:k]) and all(g is not None and g.abs().sum() > 0 for g in c[k:])


@pytest.mark.parametrize("missing, message", [
    (("next", "agents", "reward"),
     r"MADDPGLoss needs .*\('next', 'agents', 'reward'\).*loss\.set_keys\(reward="),
    (("next", "agents", "observation"), r"MADDPGLoss needs \('next', 'agents', 'observation'\) in the batch"),
])
def test_a_missing_next_entry_is_a_key_error_naming_the_full_key(missing, message):
    data = batch()
    del data[missing]
    with pytest.raises(KeyError, match=message):
        toy_loss().qvalue_loss(data)


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="logits_reg_coeff must be a finite float >= 0"):
        toy_loss(logits_reg_coeff=-1.0)
    with pytest.raises(ValueError, match="temperature must be > 0"):
        toy_loss(temperature=0.0)
