"""COMA against hand computations: the TD(lambda) target by a plain backward loop over each trajectory
(one truncated, one terminated mid-batch and then cut by the batch end), the counterfactual advantage
by substituting each alternative action, the epsilon-mixed policy, and which parameters each term
reaches. ``coma_oracle_*`` are reused by tests/objectives/test_broken_variants.py."""
from __future__ import annotations

import numpy as np
import pytest
import torch
from damac_toys import OBS, ObsLogits, TableCritic, probabilistic_actor
from tensordict import TensorDict
from tensordict.nn import TensorDictModule

from torchrl_damac.modules import EpsilonMixedLogits, make_actor, make_critic
from torchrl_damac.objectives import COMALoss

N, A, OBS_DIM = 3, 4, 6  # agents, actions, observation size (logits in o[:A], the critic's feature in o[-1])
E, T = 2, 6
GAMMA, LMBDA = 0.9, 0.8


def toy_loss(S_scale=0.0, target_scale=1.3, **kw) -> COMALoss:
    g = torch.Generator().manual_seed(1)
    table = TableCritic(torch.randn(N, A, generator=g), S_scale * torch.randn(N, N, A, generator=g))
    critic = TensorDictModule(table, in_keys=[OBS, ("agents", "action")],
                              out_keys=[("agents", "action_value")])
    loss = COMALoss(probabilistic_actor(ObsLogits(A)), critic, gamma=GAMMA, lmbda=LMBDA, **kw)
    loss.target_qvalue_network_params["module", "scale"].data.fill_(target_scale)  # target != current critic
    return loss


def trajectories(seed=0) -> TensorDict:
    """``[E, T]``: trajectory 0 is truncated at its last step; trajectory 1 terminates at t = 2, a new
    episode starts at t = 3 and is cut by the batch end (no done)."""
    g = torch.Generator().manual_seed(seed)
    obs = torch.randn(E, T + 1, N, OBS_DIM, generator=g)
    done = torch.zeros(E, T, 1, dtype=torch.bool)
    terminated = torch.zeros_like(done)
    truncated = torch.zeros_like(done)
    done[0, -1] = truncated[0, -1] = True
    done[1, 2] = terminated[1, 2] = True
    next_obs = obs[:, 1:].clone()
    root_obs = obs[:, :-1].clone()
    root_obs[1, 3] = torch.randn(N, OBS_DIM, generator=g)  # the reset observation of the new episode
    agents = lambda o, **x: TensorDict({"observation": o, **x}, [E, T, N])  # noqa: E731
    return TensorDict({
        "agents": agents(root_obs, action=torch.randint(A, (E, T, N), generator=g)),
        "next": TensorDict({
            "agents": agents(next_obs, reward=torch.randn(E, T, N, 1, generator=g)),
            "done": done, "terminated": terminated, "truncated": truncated,
        }, [E, T]),
    }, [E, T])


def _q(loss, obs, action, params):
    """Q_i(o, (., u_-i)) [.., n, A] of the toy critic with ``params``."""
    td = TensorDict({"agents": TensorDict({"observation": obs, "action": action}, obs.shape[:-1])},
                    obs.shape[:-2])
    with params.to_module(loss.qvalue_network):
        return loss.qvalue_network(td)["agents", "action_value"]


def coma_oracle_target(loss, data) -> np.ndarray:
    """G_t by a backward loop: G_t = r_t + gamma (1 - term_t) [(1 - lmbda) q_{t+1} + lmbda G_{t+1}] inside a
    trajectory, G_t = r_t + gamma (1 - term_t) V(o_{t+1}) at its end (done) and at the batch's last step,
    with q_t the target critic at the taken actions and V the current policy's expectation of it."""
    tp = loss.target_qvalue_network_params
    obs, action = data["agents", "observation"], data["agents", "action"]
    next_obs = data["next", "agents", "observation"]
    q = _q(loss, obs, action, tp).gather(-1, action.unsqueeze(-1)).squeeze(-1).detach().numpy()  # [E, T, n]
    pi_next = torch.softmax(next_obs[..., :A], -1)  # the toy policy reads its logits from o[:A]
    # the toy critic ignores the others' actions when S = 0, so V is exact whatever u'_-i is drawn
    v_next = (pi_next * _q(loss, next_obs, torch.zeros(E, T, N, dtype=torch.long),
                           tp)).sum(-1).detach().numpy()
    r = data["next", "agents", "reward"].squeeze(-1).numpy()
    done = data["next", "done"].squeeze(-1).numpy()
    term = data["next", "terminated"].squeeze(-1).numpy()
    G = np.zeros((E, T, N))
    for e in range(E):
        for t in reversed(range(T)):
            if done[e, t] or t == T - 1:
                G[e, t] = r[e, t] + loss.gamma * (1 - term[e, t]) * v_next[e, t]
            else:
                G[e, t] = r[e, t] + loss.gamma * (1 - term[e, t]) * (
                    (1 - loss.lmbda) * q[e, t + 1] + loss.lmbda * G[e, t + 1])
    return G


def coma_oracle_actor(loss, data) -> tuple[np.ndarray, float]:
    """A_i = Q_i(o, u)[u_i] - sum_a pi_i(a) Q_i(o, (a, u_-i)), each Q read by putting a in agent i's slot
    and querying the current critic; loss = -mean(A * log pi(u_i)) - c_H mean H."""
    flat = data.reshape(-1)
    obs, action = flat["agents", "observation"], flat["agents", "action"]
    log_pi = torch.log_softmax(obs[..., :A], -1)
    pi = log_pi.exp()
    B = obs.shape[0]
    cp = loss.qvalue_network_params
    adv = np.zeros((B, N))
    for i in range(N):
        values = []
        for a in range(A):
            u = action.clone()
            u[:, i] = a
            values.append(_q(loss, obs, u, cp)[:, i, a])
        values = torch.stack(values, -1)  # [B, A]
        taken = values.gather(-1, action[:, i:i + 1]).squeeze(-1)
        adv[:, i] = (taken - (pi[:, i] * values).sum(-1)).detach().numpy()
    logp_taken = log_pi.gather(-1, action.unsqueeze(-1)).squeeze(-1).detach().numpy()
    entropy = float(-(pi * log_pi).sum(-1).mean())
    return adv, float(-(adv * logp_taken).mean() - loss.entropy_coeff * entropy)


def test_td_lambda_target_matches_backward_loop():
    loss, data = toy_loss(), trajectories()
    target = loss.compute_value_target(data).squeeze(-1).numpy()  # [E, T, n]
    np.testing.assert_allclose(target, coma_oracle_target(loss, data), rtol=1e-5, atol=1e-5)
    assert torch.equal(data["agents", "value_target"].squeeze(-1), torch.as_tensor(target))


def test_truncation_bootstraps_and_termination_does_not():
    """The truncated step's target carries gamma * V(o_{t+1}); the terminated step's is r alone."""
    loss, data = toy_loss(), trajectories()
    target = loss.compute_value_target(data)
    r = data["next", "agents", "reward"]
    assert torch.allclose(target[1, 2], r[1, 2])  # terminated
    assert not torch.allclose(target[0, -1], r[0, -1])  # truncated: bootstrapped


@pytest.mark.parametrize("lmbda", [0.0, 1.0])
def test_td_lambda_limits(lmbda):
    """lmbda = 0 is TD(0) at the next taken action; lmbda = 1 the discounted return to the end."""
    loss = toy_loss()
    loss.make_value_estimator(lmbda=lmbda)
    data = trajectories()
    np.testing.assert_allclose(loss.compute_value_target(data).squeeze(-1).numpy(),
                               coma_oracle_target(loss, data), rtol=1e-5, atol=1e-5)


def test_counterfactual_advantage_and_actor_loss():
    loss, data = toy_loss(S_scale=1.0, entropy_coeff=0.05), trajectories()
    flat = data.reshape(-1)
    loss_actor, meta = loss.actor_loss(flat)
    adv, expected = coma_oracle_actor(loss, data)
    np.testing.assert_allclose(meta["advantage"].squeeze(-1).numpy(), adv, rtol=1e-5, atol=1e-5)
    assert float(loss_actor.detach()) == pytest.approx(expected, rel=1e-5, abs=1e-6)


def test_critic_loss_is_squared_error_to_the_targets():
    loss, data = toy_loss(S_scale=1.0), trajectories()
    loss.compute_value_target(data)
    flat = data.reshape(-1)
    loss_q, _ = loss.qvalue_loss(flat)
    action = flat["agents", "action"]
    q = _q(loss, flat["agents", "observation"], action, loss.qvalue_network_params).gather(
        -1, action.unsqueeze(-1))
    expected = (q - flat["agents", "value_target"]).pow(2).sum((-2, -1)).mean()
    assert float(loss_q.detach()) == pytest.approx(float(expected.detach()), rel=1e-6)


def test_each_term_reaches_only_its_network():
    torch.manual_seed(0)
    actor, critic = make_actor(N, OBS_DIM, A, num_cells=8), make_critic(N, OBS_DIM, A, num_cells=8)
    loss = COMALoss(actor, critic)
    data = trajectories()
    loss.compute_value_target(data)
    flat = data.reshape(-1)
    for term, reached, untouched in (("qvalue_loss", "qvalue_network_params", "actor_network_params"),
                                     ("actor_loss", "actor_network_params", "qvalue_network_params")):
        loss.zero_grad(set_to_none=True)
        getattr(loss, term)(flat)[0].backward()
        assert all(p.grad is not None and p.grad.abs().sum() > 0
                   for p in getattr(loss, reached).values(True, True))
        assert all(p.grad is None for p in getattr(loss, untouched).values(True, True))
        assert all(p.grad is None for p in loss.target_qvalue_network_params.values(True, True))


def test_qvalue_loss_needs_the_targets():
    loss, data = toy_loss(), trajectories()
    with pytest.raises(KeyError, match="compute_value_target"):
        loss.qvalue_loss(data.reshape(-1))


@pytest.mark.parametrize("missing, message", [
    (("next", "agents", "reward"),
     r"COMALoss needs .*\('next', 'agents', 'reward'\).*loss\.set_keys\(reward="),
    (("next", "agents", "observation"), r"COMALoss needs \('next', 'agents', 'observation'\) in the batch"),
])
def test_a_missing_next_entry_is_a_key_error_naming_the_full_key(missing, message):
    loss, data = toy_loss(), trajectories()
    del data[missing]
    with pytest.raises(KeyError, match=message):
        loss.compute_value_target(data)


def test_epsilon_mixed_policy():
    """log((1 - eps) softmax + eps / A): probabilities sum to 1, argmax unchanged, eps = 0 is the softmax."""
    logits = torch.randn(7, N, A)
    mix = EpsilonMixedLogits(0.3)
    probs = mix(logits).exp()
    np.testing.assert_allclose(probs.sum(-1).numpy(), 1.0, rtol=1e-6)
    np.testing.assert_allclose(probs.numpy(), (0.7 * torch.softmax(logits, -1) + 0.3 / A).numpy(), rtol=1e-6)
    assert torch.equal(probs.argmax(-1), logits.argmax(-1))
    mix.set_epsilon(0.0)
    np.testing.assert_allclose(mix(logits).exp().numpy(), torch.softmax(logits, -1).numpy(), rtol=1e-6)
    with pytest.raises(ValueError, match="epsilon must be in"):
        mix.set_epsilon(1.5)


def test_epsilon_anneals_as_pymarl_and_enters_log_pi():
    from torchrl_damac.algorithms import Coma, ComaConfig

    algo = Coma(ComaConfig(hidden=8, epsilon_anneal_steps=1000), N, OBS_DIM, A)
    for steps, eps in ((0, 0.5), (500, 0.255), (1000, 0.01), (5000, 0.01)):
        algo.set_env_steps(steps)
        assert float(algo._mixing.epsilon) == pytest.approx(eps)
    algo.set_env_steps(0)
    obs = TensorDict({"agents": TensorDict({"observation": torch.randn(4, N, OBS_DIM)}, [4, N])}, [4])
    logits = algo.actor(obs)["agents", "logits"]
    assert float(logits.exp().min()) >= 0.5 / A - 1e-6  # every action keeps eps / A
