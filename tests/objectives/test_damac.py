"""DAMACLoss against independent computations: eq. 2 by hand, eq. 3 against the analytic policy gradient."""
from __future__ import annotations

import doctest
import math
import warnings

import numpy as np
import pytest
import torch
from damac_toys import AgentLogits, ObsLogits, probabilistic_actor, table_critic, transitions
from torch import nn
from torchrl.objectives import SoftUpdate

import torchrl_damac.objectives.damac as damac_module
from torchrl_damac.modules import make_actor, make_critic
from torchrl_damac.objectives import DAMACLoss, expand_to_agents
from torchrl_damac.objectives.damac import sample_categorical

N, A = 2, 3  # agents, actions of the handmade cases


def make_loss(actor, critic, gamma=0.9, **kw):
    loss = DAMACLoss(actor, critic, **kw)
    loss.make_value_estimator(gamma=gamma)
    updater = SoftUpdate(loss, tau=0.1)
    return loss, updater


def scale_params(params, factor):
    """Multiply every trainable parameter of a functional parameter set (the toys' ``scale``/``theta``)."""
    with torch.no_grad():
        for p in params.values(True, True):
            if isinstance(p, nn.Parameter):
                p.mul_(factor)


def softmax(x):
    e = np.exp(x - x.max())
    return e / e.sum()


# --------------------------------------------------------------------------------------------- eq. 2
def handmade_batch(seed=0, B=4):
    """obs [B, n, A + 1]: the first A entries are the policy's logits, the last the critic's state feature."""
    g = torch.Generator().manual_seed(seed)
    obs = torch.randn(B, N, A + 1, generator=g)
    next_obs = torch.randn(B, N, A + 1, generator=g)
    action = torch.randint(A, (B, N), generator=g)
    reward = torch.randn(B, N, 1, generator=g)
    lam_now = torch.rand(B, N, 1, generator=g) * 0.9 + 0.1
    lam_next = torch.rand(B, N, 1, generator=g) * 0.9 + 0.1
    terminated = torch.tensor([[False], [True], [False], [False]])[:B]
    truncated = torch.tensor([[False], [False], [True], [False]])[:B]
    return obs, action, next_obs, reward, terminated, truncated, lam_now, lam_next


@pytest.mark.parametrize("lambda_reading", ["next", "current"])
def test_critic_target_exact_over_own_action(lambda_reading):
    """y_i = r_i + beta lambda_i + gamma (1 - terminated) sum_u pi_target(u|o'_i) Q_target_i(o')[u], by hand.

    The critic ignores the others' actions here (S = 0), so the target is deterministic. Current
    parameters are rescaled after construction: the target must use the original (target) ones and
    Q(o, u) the current ones. Row 1 is terminated (no bootstrap), row 2 truncated (bootstraps).
    """
    T = torch.tensor([[1.0, -2.0, 0.5], [0.3, 0.7, -1.1]])
    actor_scale, critic_scale, beta, gamma = 1.5, 2.0, 0.7, 0.9
    loss, _ = make_loss(
        probabilistic_actor(ObsLogits(A, actor_scale)), table_critic(T, torch.zeros(N, N, A), critic_scale),
        gamma=gamma, beta=beta, lambda_reading=lambda_reading,
    )
    scale_params(loss.actor_network_params, 3.0)  # current policy != target policy
    scale_params(loss.qvalue_network_params, -0.5)  # current critic != target critic
    obs, action, next_obs, reward, term, trunc, lam_now, lam_next = handmade_batch()
    batch = transitions(obs, action, next_obs, reward, term, trunc, lam_now, lam_next)
    out = loss(batch)

    on, nn_, Tn = obs.numpy(), next_obs.numpy(), T.numpy()
    lam = (lam_next if lambda_reading == "next" else lam_now).numpy()
    expected_loss, abs_td = 0.0, np.zeros((4, N))
    for b in range(4):
        for i in range(N):
            pi_t = softmax(actor_scale * nn_[b, i, :A])
            q_next = critic_scale * Tn[i] * nn_[b, i, -1]
            bootstrap = 0.0 if term[b, 0] else gamma * float(pi_t @ q_next)
            y = float(reward[b, i, 0]) + beta * float(lam[b, i, 0]) + bootstrap
            q_taken = critic_scale * -0.5 * Tn[i, action[b, i]] * on[b, i, -1]
            expected_loss += (q_taken - y) ** 2 / 4
            abs_td[b, i] = abs(q_taken - y)
    assert out["loss_qvalue"].item() == pytest.approx(expected_loss, rel=1e-5)
    assert out["td_error"].item() == pytest.approx(abs_td.mean(), rel=1e-5)
    np.testing.assert_allclose(batch["td_error"].numpy(), abs_td.mean(1), rtol=1e-5)  # priority [B]
    assert out["lambda_term"].item() == pytest.approx(beta * lam.mean(), rel=1e-6)


def test_critic_target_others_sampled_from_target_policy():
    """With one-hot target policies u'_j is determined: the others' actions in Q_target are pi_target's.

    The current policy prefers other actions, and the buffer holds yet others, so using either
    instead of the target policy changes the target.
    """
    g = torch.Generator().manual_seed(1)
    T, S = torch.randn(N, A, generator=g), torch.randn(N, N, A, generator=g)
    B, gamma = 5, 0.8
    loss, _ = make_loss(probabilistic_actor(ObsLogits(A, 1.0)), table_critic(T, S, 1.0), gamma=gamma,
                        beta=0.0)
    scale_params(loss.actor_network_params, -1.0)  # current policy: argmin of the target's logits
    obs = torch.randn(B, N, A + 1, generator=g)
    next_obs = torch.randn(B, N, A + 1, generator=g)
    target_choice = torch.randint(A, (B, N), generator=g)
    next_obs[..., :A] = -1e9  # logits: -inf except the chosen action, so pi_target is one-hot
    next_obs[..., :A].scatter_(-1, target_choice.unsqueeze(-1), 0.0)
    action = (target_choice + 1) % A
    reward = torch.randn(B, N, 1, generator=g)
    batch = transitions(obs, action, next_obs, reward, torch.zeros(B, 1, dtype=torch.bool))
    out = loss(batch)

    expected = 0.0
    for b in range(B):
        for i in range(N):
            u_next = target_choice[b].tolist()
            q_next = float(T[i, u_next[i]] * next_obs[b, i, -1])
            q_next += sum(float(S[i, j, u_next[j]]) for j in range(N) if j != i)
            y = float(reward[b, i, 0]) + gamma * q_next
            q = float(T[i, action[b, i]] * obs[b, i, -1])
            q += sum(float(S[i, j, action[b, j]]) for j in range(N) if j != i)
            expected += (q - y) ** 2 / B
    assert out["loss_qvalue"].item() == pytest.approx(expected, rel=1e-5)


def test_critic_target_expectation_over_sampled_others():
    """Averaged over many draws, y matches the full expectation over u' ~ pi_target (enumerated)."""
    g = torch.Generator().manual_seed(2)
    T, S = torch.randn(N, A, generator=g), torch.randn(N, N, A, generator=g)
    gamma, copies = 0.9, 40_000
    loss, _ = make_loss(probabilistic_actor(ObsLogits(A, 1.0)), table_critic(T, S, 1.0), gamma=gamma,
                        beta=0.0)
    next_obs = torch.randn(1, N, A + 1, generator=g)
    obs = torch.zeros(copies, N, A + 1)  # Q(o, u) = 0 (state feature 0, S zeroed below) -> loss = mean y^2
    batch = transitions(obs, torch.zeros(copies, N, dtype=torch.long),
                        next_obs.expand(copies, -1, -1).clone(), torch.zeros(copies, N, 1),
                        torch.zeros(copies, 1, dtype=torch.bool))
    torch.manual_seed(0)
    with torch.no_grad():
        value = loss._next_state_value(batch)  # [copies, n, 1]
    pis = [softmax(next_obs[0, j, :A].numpy()) for j in range(N)]
    for i in range(N):
        exact = 0.0
        for u in np.ndindex(*(A,) * N):  # all joint actions
            p = np.prod([pis[j][u[j]] for j in range(N)])
            q = float(T[i, u[i]] * next_obs[0, i, -1]) + sum(float(S[i, j, u[j]]) for j in range(N) if j != i)
            exact += p * q
        mean, se = value[:, i, 0].mean().item(), value[:, i, 0].std().item() / math.sqrt(copies)
        assert abs(mean - exact) < 5 * se + 1e-6, (i, mean, exact, se)


def test_gamma_from_make_value_estimator():
    T = torch.tensor([[1.0, 2.0, 3.0], [-1.0, 0.0, 1.0]])
    obs, action, next_obs, reward, term, trunc, lam_now, lam_next = handmade_batch(B=1)
    batch = transitions(obs, action, next_obs, reward, term, trunc, lam_now, lam_next)
    losses = {}
    for gamma in (0.0, 0.5):
        loss, _ = make_loss(probabilistic_actor(ObsLogits(A)), table_critic(T, torch.zeros(N, N, A)),
                            gamma=gamma)
        losses[gamma] = loss.qvalue_loss(batch)[1]["target"]
    y0, y5 = losses[0.0][0, :, 0], losses[0.5][0, :, 0]
    for i in range(N):
        v = float(softmax(next_obs[0, i, :A].numpy()) @ (T[i].numpy() * float(next_obs[0, i, -1])))
        assert y0[i].item() == pytest.approx(float(reward[0, i, 0] + lam_next[0, i, 0]), rel=1e-6)
        assert y5[i].item() == pytest.approx(y0[i].item() + 0.5 * v, rel=1e-5)


# --------------------------------------------------------------------------------------------- eq. 3
@pytest.mark.parametrize("beta, entropy_coeff, cross", [(0.0, 0.0, 0.0), (1.0, 0.0, 1.0), (0.0, 0.3, 0.0)])
def test_actor_gradient_matches_analytic_policy_gradient(beta, entropy_coeff, cross):
    """Single state, softmax policies pi_i = softmax(theta_i), fixed critic table Q_i[u] (+ others' term).

    d/dtheta_i of loss_actor must average to -(1/n) [pi_i (Q_i - b_i) + c_H dH/dtheta_i] with
    b_i = pi_i . Q_i and dH/dtheta_i = -pi_i (log pi_i + H_i). The buffer's actions are all 0 (the loss must
    sample its own); with beta = 1 a random state utility lambda in (0, 1] is added, which leaves the
    expectation unchanged (it only adds variance); cross = 1 adds the others' actions to Q, which the
    counterfactual baseline removes.
    """
    theta = torch.tensor([[0.2, -0.4, 0.9], [1.0, 0.0, -1.0]])
    T = torch.tensor([[1.0, -0.5, 0.25], [-1.0, 2.0, 0.5]])
    S = cross * torch.tensor([[[0.0, 0.0, 0.0], [3.0, -2.0, 1.0]], [[-1.0, 4.0, 0.0], [0.0, 0.0, 0.0]]])
    loss, _ = make_loss(probabilistic_actor(AgentLogits(theta)), table_critic(T, S), beta=beta,
                        entropy_coeff=entropy_coeff, lambda_reading="current")
    B = 200_000
    g = torch.Generator().manual_seed(3)
    obs = torch.ones(B, N, A + 1)  # state feature 1: Q_i(u, u_-i) = T[i, u] + sum_j S[i, j, u_j]
    batch = transitions(obs, torch.zeros(B, N, dtype=torch.long), obs, torch.zeros(B, N, 1),
                        torch.zeros(B, 1, dtype=torch.bool),
                        lambda_now=torch.rand(B, N, 1, generator=g) * 0.99 + 0.01)
    torch.manual_seed(4)
    loss_actor, _ = loss.actor_loss(batch)
    (grad,) = torch.autograd.grad(loss_actor, [p for p in loss.actor_network_params.values(True, True)])
    for i in range(N):
        pi = softmax(theta[i].numpy().astype(np.float64))
        q = T[i].numpy().astype(np.float64)
        policy_gradient = pi * (q - pi @ q)
        entropy = -(pi * np.log(pi)).sum()
        entropy_gradient = -pi * (np.log(pi) + entropy)
        expected = -(policy_gradient + entropy_coeff * entropy_gradient) / N
        np.testing.assert_allclose(grad[i].numpy(), expected, atol=0.003)  # ~6 standard errors
    assert np.abs(policy_gradient).max() > 0.1  # the case is not trivially zero


@pytest.mark.parametrize("lambda_in_actor", [True, False])
def test_actor_loss_exact_for_given_samples(monkeypatch, lambda_in_actor):
    """With the draw u ~ pi(o) fixed, loss_actor is
    -mean log pi_i(u_i) (Q_i(u_i, u_-i) - b_i + beta lambda_i) - c_H mean H_i
    with b_i = sum_u' pi_i(u') Q_i(u', u_-i), computed here by hand (the others' term included);
    with lambda_in_actor=False the beta lambda_i term is absent."""
    g = torch.Generator().manual_seed(5)
    T, S = torch.randn(N, A, generator=g), torch.randn(N, N, A, generator=g)
    beta, c_h, B = 0.5, 0.2, 3
    loss, _ = make_loss(probabilistic_actor(ObsLogits(A, 1.0)), table_critic(T, S), beta=beta,
                        entropy_coeff=c_h, lambda_in_actor=lambda_in_actor)
    obs = torch.randn(B, N, A + 1, generator=g)
    lam_next = torch.rand(B, N, 1, generator=g)
    drawn = torch.tensor([[0, 2], [1, 1], [2, 0]])
    monkeypatch.setattr(damac_module, "sample_categorical", lambda probs: drawn.clone())
    batch = transitions(obs, torch.zeros(B, N, dtype=torch.long), torch.randn(B, N, A + 1, generator=g),
                        torch.zeros(B, N, 1), torch.zeros(B, 1, dtype=torch.bool), lambda_next=lam_next)
    value, meta = loss.actor_loss(batch)
    expected, advantages = 0.0, np.zeros((B, N))
    for b in range(B):
        for i in range(N):
            pi = softmax(obs[b, i, :A].numpy().astype(np.float64))
            others = sum(float(S[i, j, drawn[b, j]]) for j in range(N) if j != i)
            q = T[i].numpy() * float(obs[b, i, -1]) + others  # Q_i(u', u_-i) for every u'
            advantages[b, i] = q[drawn[b, i]] - pi @ q
            weight = advantages[b, i] + (beta * float(lam_next[b, i, 0]) if lambda_in_actor else 0.0)
            entropy = -(pi * np.log(pi)).sum()
            expected += (-np.log(pi[drawn[b, i]]) * weight - c_h * entropy) / (B * N)
    assert value.item() == pytest.approx(expected, rel=1e-5)
    np.testing.assert_allclose(meta["advantage"].numpy(), advantages, rtol=1e-5, atol=1e-6)


def test_actor_advantage_and_baseline_on_one_sample():
    """One sample with a deterministic (one-hot) current policy: A_i = Q_i[u_i] - b_i = 0 exactly,
    and log pi(u_i) = 0, so loss_actor = -c_H * mean H = 0."""
    theta = torch.tensor([[0.0, -1e9, -1e9], [-1e9, -1e9, 0.0]])
    loss, _ = make_loss(probabilistic_actor(AgentLogits(theta)),
                        table_critic(torch.randn(N, A), torch.randn(N, N, A)))
    obs = torch.ones(3, N, A + 1)
    batch = transitions(obs, torch.zeros(3, N, dtype=torch.long), obs, torch.zeros(3, N, 1),
                        torch.zeros(3, 1, dtype=torch.bool), lambda_next=torch.ones(3, N, 1))
    value, meta = loss.actor_loss(batch)
    assert value.item() == pytest.approx(0.0, abs=1e-6)
    assert meta["advantage"].abs().max().item() == pytest.approx(0.0, abs=1e-5)


# ------------------------------------------------------------------------------------ beta and lambda
@pytest.mark.parametrize("lambda_reading", ["next", "current"])
def test_beta_zero_ignores_lambda(lambda_reading):
    torch.manual_seed(0)
    loss, _ = make_loss(make_actor(N, 6), make_critic(N, 6), beta=0.0, lambda_reading=lambda_reading)
    obs, next_obs = torch.randn(8, N, 6), torch.randn(8, N, 6)
    action, reward = torch.randint(5, (8, N)), torch.randn(8, N, 1)
    done = torch.zeros(8, 1, dtype=torch.bool)
    results = []
    for lam in (torch.full((8, N, 1), 0.1), torch.rand(8, N, 1), None):
        batch = transitions(obs, action, next_obs, reward, done, lambda_now=lam, lambda_next=lam)
        torch.manual_seed(1)
        out = loss(batch)
        grads = torch.autograd.grad(out["loss_actor"] + out["loss_qvalue"], list(loss.parameters()))
        results.append((out, grads))
    for out, grads in results[1:]:
        for key in ("loss_actor", "loss_qvalue", "td_error", "lambda_term"):
            assert torch.equal(out[key], results[0][0][key]), key
        for g0, g1 in zip(results[0][1], grads):
            assert torch.equal(g0, g1)
    assert results[0][0]["lambda_term"].item() == 0.0


def test_beta_is_a_schedulable_buffer():
    T = torch.tensor([[1.0, 2.0, 3.0], [-1.0, 0.0, 1.0]])
    loss, _ = make_loss(probabilistic_actor(ObsLogits(A)), table_critic(T, torch.zeros(N, N, A)), beta=1.0)
    obs, action, next_obs, reward, term, trunc, lam_now, lam_next = handmade_batch()
    batch = transitions(obs, action, next_obs, reward, term, trunc, lam_now, lam_next)
    y1 = loss.qvalue_loss(batch)[1]["target"]
    loss.beta = 0.25
    assert "beta" in dict(loss.named_buffers()) and loss.beta.item() == 0.25
    y2 = loss.qvalue_loss(batch)[1]["target"]
    torch.testing.assert_close(y1 - y2, 0.75 * lam_next)
    with pytest.raises(ValueError, match="-0.5"):
        loss.beta = -0.5
    assert loss.beta.item() == 0.25


def test_bad_arguments_are_named():
    actor, critic = make_actor(N, 4), make_critic(N, 4)
    with pytest.raises(ValueError, match=r"beta.*-1\.0"):
        DAMACLoss(actor, critic, beta=-1.0)
    with pytest.raises(ValueError, match="entropy_coeff"):
        DAMACLoss(actor, critic, entropy_coeff=-0.1)
    with pytest.raises(ValueError, match="'previous'"):
        DAMACLoss(actor, critic, lambda_reading="previous")
    with pytest.raises(ValueError, match="'median'"):
        DAMACLoss(actor, critic, priority_reduction="median")
    with pytest.raises(TypeError, match="lambda_in_actor.*'yes'"):
        DAMACLoss(actor, critic, lambda_in_actor="yes")
    with pytest.raises(TypeError, match="get_dist"):
        DAMACLoss(critic, critic)
    loss = DAMACLoss(actor, critic)
    with pytest.raises(ValueError, match="not_a_key"):
        loss.set_keys(not_a_key=("agents", "x"))


def test_missing_or_misshapen_lambda():
    loss, _ = make_loss(make_actor(N, 4), make_critic(N, 4), beta=1.0)
    obs = torch.randn(3, N, 4)
    base = dict(obs=obs, action=torch.zeros(3, N, dtype=torch.long), next_obs=obs,
                reward=torch.zeros(3, N, 1), terminated=torch.zeros(3, 1, dtype=torch.bool))
    with pytest.raises(KeyError, match="lambda"):
        loss(transitions(**base))
    with pytest.raises(ValueError, match=r"\[3, 2, 1\]"):
        loss(transitions(**base, lambda_next=torch.rand(3, N)))


REWARD_MISSING = r"\('next', 'agents', 'reward'\).*loss\.set_keys\(reward=\.\.\.\)"
NEXT_OBS_MISSING = r"needs \('next', 'agents', 'observation'\) in the batch"


@pytest.mark.parametrize("missing, message, term", [
    (("next", "agents", "reward"), REWARD_MISSING, "qvalue_loss"),
    (("next", "agents", "reward"), REWARD_MISSING, "actor_loss"),  # beta * lambda takes the reward's shape
    (("next", "agents", "reward"), REWARD_MISSING, "forward"),
    (("next", "agents", "observation"), NEXT_OBS_MISSING, "qvalue_loss"),
    (("next", "agents", "observation"), NEXT_OBS_MISSING, "forward"),
])
def test_a_missing_next_entry_is_a_key_error_naming_the_full_key(missing, message, term):
    loss, _ = make_loss(make_actor(N, 4), make_critic(N, 4), beta=1.0)
    obs = torch.randn(3, N, 4)
    data = transitions(obs=obs, action=torch.zeros(3, N, dtype=torch.long), next_obs=obs,
                       reward=torch.zeros(3, N, 1), terminated=torch.zeros(3, 1, dtype=torch.bool),
                       lambda_now=torch.rand(3, N, 1), lambda_next=torch.rand(3, N, 1))
    del data[missing]
    with pytest.raises(KeyError, match=message):
        getattr(loss, term)(data)


# ---------------------------------------------------------------------------------- keys and flags
def test_expand_to_agents():
    flag = torch.tensor([[True], [False]])
    out = expand_to_agents(flag, torch.Size([2, 3, 1]))
    assert out.shape == (2, 3, 1) and out[0].all() and not out[1].any()
    per_agent = torch.zeros(2, 3, 1, dtype=torch.bool)
    assert expand_to_agents(per_agent, per_agent.shape) is per_agent
    with pytest.raises(ValueError, match=r"\[2, 2\]"):
        expand_to_agents(torch.zeros(2, 2, dtype=torch.bool), torch.Size([2, 3, 1]), "done")


def test_per_agent_done_keys_give_the_same_loss():
    """set_keys(done=("agents","done"), terminated=("agents","terminated")) with [B, n, 1] flags."""
    T = torch.tensor([[1.0, 2.0, 3.0], [-1.0, 0.0, 1.0]])
    obs, action, next_obs, reward, term, trunc, lam_now, lam_next = handmade_batch()
    batch = transitions(obs, action, next_obs, reward, term, trunc, lam_now, lam_next)
    loss, _ = make_loss(probabilistic_actor(ObsLogits(A)), table_critic(T, torch.zeros(N, N, A)))
    y_root = loss.qvalue_loss(batch)[1]["target"]
    batch["next", "agents", "done"] = batch["next", "done"].unsqueeze(-1).expand(4, N, 1).clone()
    batch["next", "agents", "terminated"] = batch["next", "terminated"].unsqueeze(-1).expand(4, N, 1).clone()
    del batch["next", "terminated"], batch["next", "done"]
    loss.set_keys(done=("agents", "done"), terminated=("agents", "terminated"))
    assert ("next", "agents", "terminated") in loss.in_keys
    torch.testing.assert_close(loss.qvalue_loss(batch)[1]["target"], y_root)


def test_in_keys_follow_lambda_reading():
    actor, critic = make_actor(N, 4), make_critic(N, 4)
    assert ("next", "agents", "lambda") in DAMACLoss(actor, critic).in_keys
    current = DAMACLoss(actor, critic, lambda_reading="current").in_keys
    assert ("agents", "lambda") in current and ("next", "agents", "lambda") not in current


def test_priority_max_reduction():
    T = torch.tensor([[1.0, 2.0, 3.0], [-1.0, 0.0, 1.0]])
    obs, action, next_obs, reward, term, trunc, lam_now, lam_next = handmade_batch()
    batch = transitions(obs, action, next_obs, reward, term, trunc, lam_now, lam_next)
    loss, _ = make_loss(probabilistic_actor(ObsLogits(A)), table_critic(T, torch.zeros(N, N, A)),
                        priority_reduction="max")
    td = loss.qvalue_loss(batch)[1]["td_error"]
    loss(batch)
    assert batch["td_error"].shape == (4,)
    torch.testing.assert_close(batch["td_error"], td.abs().amax(dim=(-2, -1)))


def test_priority_weights_reweight_the_critic_loss():
    T = torch.tensor([[1.0, 2.0, 3.0], [-1.0, 0.0, 1.0]])
    obs, action, next_obs, reward, term, trunc, lam_now, lam_next = handmade_batch()
    batch = transitions(obs, action, next_obs, reward, term, trunc, lam_now, lam_next)
    loss, _ = make_loss(probabilistic_actor(ObsLogits(A)), table_critic(T, torch.zeros(N, N, A)))
    td = loss.qvalue_loss(batch)[1]["td_error"]
    weights = torch.tensor([0.0, 1.0, 2.0, 0.5])
    batch["priority_weight"] = weights
    # TorchRL's weighted mean: sum_b w_b l_b / sum_b w_b
    expected = (weights * td.pow(2).sum(dim=(-2, -1))).sum() / weights.sum()
    torch.testing.assert_close(loss.qvalue_loss(batch)[0], expected)


# --------------------------------------------------------------------------- parameters and targets
def real_loss_and_batch(n=3, obs_dim=6, B=16, seed=0):
    torch.manual_seed(seed)
    loss, updater = make_loss(make_actor(n, obs_dim), make_critic(n, obs_dim), beta=1.0)
    g = torch.Generator().manual_seed(seed)
    batch = transitions(torch.randn(B, n, obs_dim, generator=g), torch.randint(5, (B, n), generator=g),
                        torch.randn(B, n, obs_dim, generator=g), torch.randn(B, n, 1, generator=g),
                        torch.zeros(B, 1, dtype=torch.bool), lambda_next=torch.rand(B, n, 1, generator=g))
    return loss, updater, batch


def test_each_loss_reaches_only_its_network():
    loss, _, batch = real_loss_and_batch()
    actor_params = list(loss.actor_network_params.values(True, True))
    critic_params = list(loss.qvalue_network_params.values(True, True))
    assert {id(p) for p in loss.parameters()} == {id(p) for p in actor_params + critic_params}
    out = loss(batch)
    actor_grads = torch.autograd.grad(out["loss_actor"], actor_params + critic_params, allow_unused=True,
                                      retain_graph=True)
    critic_grads = torch.autograd.grad(out["loss_qvalue"], actor_params + critic_params, allow_unused=True)
    k = len(actor_params)
    assert all(g is not None and g.abs().sum() > 0 for g in actor_grads[:k])
    assert all(g is None for g in actor_grads[k:])
    assert all(g is None for g in critic_grads[:k])
    assert all(g is not None and g.abs().sum() > 0 for g in critic_grads[k:])
    for name in ("td_error", "advantage", "lambda_term", "entropy", "q_mean", "target_mean"):
        assert not out[name].requires_grad and torch.isfinite(out[name])


def test_soft_update_moves_both_targets_by_tau():
    """One SoftUpdate step: target' = (1 - tau) target + tau param for every entry of both targets."""
    loss, updater, batch = real_loss_and_batch()
    optim = torch.optim.SGD(loss.parameters(), lr=0.5)
    out = loss(batch)
    (out["loss_actor"] + out["loss_qvalue"]).backward()
    optim.step()
    names = ("actor_network", "qvalue_network")
    before = {name: getattr(loss, f"target_{name}_params").clone() for name in names}
    for name in names:  # the step moved the parameters away from their targets
        gap = (getattr(loss, f"{name}_params").data - before[name]).abs()
        assert max(v.max().item() for v in gap.values(True, True)) > 1e-3
    updater.step()
    for name in names:
        params, after = getattr(loss, f"{name}_params").data, getattr(loss, f"target_{name}_params")
        for key, value in after.items(True, True):
            torch.testing.assert_close(value, 0.9 * before[name][key] + 0.1 * params[key], rtol=0, atol=1e-7)


def test_no_delay_uses_current_parameters_as_targets():
    T = torch.tensor([[1.0, 2.0, 3.0], [-1.0, 0.0, 1.0]])
    loss = DAMACLoss(probabilistic_actor(ObsLogits(A)), table_critic(T, torch.zeros(N, N, A)),
                     delay_actor=False, delay_qvalue=False)
    loss.make_value_estimator(gamma=0.9)
    obs, action, next_obs, reward, term, trunc, lam_now, lam_next = handmade_batch()
    batch = transitions(obs, action, next_obs, reward, term, trunc, lam_now, lam_next)
    y = loss.qvalue_loss(batch)[1]["target"]
    scale_params(loss.qvalue_network_params, 2.0)
    y2 = loss.qvalue_loss(batch)[1]["target"]
    not_term = ~term[:, 0]
    assert not torch.allclose(y[not_term], y2[not_term])  # the target moved with the current critic
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        loss(batch)  # no "target network updater" warning without target copies


def test_state_dict_holds_targets_and_beta():
    loss, _, _ = real_loss_and_batch()
    keys = set(loss.state_dict())
    assert "beta" in keys and "entropy_coeff" in keys
    assert any(k.startswith("target_actor_network_params") for k in keys)
    assert any(k.startswith("target_qvalue_network_params") for k in keys)


# ---------------------------------------------------------------------------------------- sampling
def test_sample_categorical_frequencies():
    probs = torch.tensor([[0.1, 0.0, 0.6, 0.3], [0.25, 0.25, 0.25, 0.25]])
    torch.manual_seed(0)
    draws = sample_categorical(probs.expand(100_000, 2, 4))
    assert draws.dtype == torch.int64 and draws.shape == (100_000, 2)
    for row in range(2):
        freq = torch.bincount(draws[:, row], minlength=4).double() / 100_000
        np.testing.assert_allclose(freq.numpy(), probs[row].numpy(), atol=0.006)
    assert (draws[:, 0] != 1).all()  # a zero-probability action is never drawn


def test_docstring_example_runs():
    result = doctest.testmod(damac_module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
