"""MAPPO through TorchRL's MAPPOLoss: its advantages equal GAE computed by hand on our environment's
rollout, its value network is centralised, and one update moves both networks; with algo.value=per_agent
each agent has its own value, fitted to and advantaged with its own reward, with algo.value=team one value
on the agents' mean reward."""
from __future__ import annotations

import numpy as np
import pytest
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_damac import make_env
from torchrl_damac.algorithms import Mappo, MappoConfig


def rollout(algo, steps=12, num_envs=3, seed=0):
    env = make_env("bottleneck", num_envs=num_envs, seed=seed, domain_knowledge=True, max_steps=8)
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        return env.rollout(steps, algo.actor, break_when_any_done=False, auto_reset=True)


def gae_by_hand(values, next_values, rewards, done, terminated, gamma, lmbda):
    """delta_t = r_t + gamma (1 - term_t) V(s_{t+1}) - V(s_t);
    A_t = delta_t + gamma lmbda (1 - done_t) A_{t+1}."""
    E, T, n = rewards.shape
    adv = np.zeros((E, T, n))
    for e in range(E):
        running = np.zeros(n)
        for t in reversed(range(T)):
            delta = rewards[e, t] + gamma * (1 - terminated[e, t]) * next_values[e, t] - values[e, t]
            running = delta + gamma * lmbda * (1 - done[e, t]) * running
            adv[e, t] = running
    return adv


def test_mappo_advantages_are_gae_by_hand():
    torch.manual_seed(0)
    algo = Mappo(MappoConfig(hidden=16, gamma=0.9, gae_lambda=0.8), 3, 18, 5)
    data = rollout(algo)  # [3, 12]: episodes of 8 steps, truncated, then a new one cut by the batch end
    with torch.no_grad():
        algo.loss.value_estimator(data, params=algo.loss.critic_network_params,
                                  target_params=algo.loss.target_critic_network_params)
        critic = algo.loss.critic_network
        values = critic(data.select(("agents", "observation")).clone())["agents", "state_value"]
        next_values = critic(data["next"].select(("agents", "observation")).clone())["agents", "state_value"]
    done = data["next", "done"].float().numpy()  # [E, T, 1]
    terminated = data["next", "terminated"].float().numpy()
    done[:, -1] = 1.0  # the batch end cuts the recursion (and bootstraps: not terminated)
    expected = gae_by_hand(values.squeeze(-1).numpy(), next_values.squeeze(-1).numpy(),
                           data["next", "agents", "reward"].squeeze(-1).numpy(), done, terminated,
                           gamma=0.9, lmbda=0.8)
    assert bool(data["next", "truncated"].any())  # the test covers a truncation inside the batch
    np.testing.assert_allclose(data["advantage"].squeeze(-1).numpy(), expected, rtol=1e-4, atol=1e-4)


def test_value_network_is_centralised():
    """Changing one agent's observation changes every agent's value (it reads all observations)."""
    algo = Mappo(MappoConfig(hidden=16), 3, 18, 5)
    data = rollout(algo)[:, 0].clone()
    critic = algo.loss.critic_network
    with torch.no_grad():
        before = critic(data.clone())["agents", "state_value"]
        data["agents", "observation"][:, 0] += 1.0
        after = critic(data.clone())["agents", "state_value"]
    assert bool(((after - before).abs() > 1e-6).all())


def test_an_update_moves_actor_and_critic():
    torch.manual_seed(0)
    algo = Mappo(MappoConfig(hidden=16, epochs=2, minibatches=2), 3, 18, 5)
    data = rollout(algo)
    actor_before = [p.detach().clone() for p in algo.loss.actor_network_params.values(True, True)]
    critic_before = [p.detach().clone() for p in algo.loss.critic_network_params.values(True, True)]
    out = algo.update(data)
    assert out["gradient_steps"] == 4 and np.isfinite(out["loss_actor"]) and np.isfinite(out["loss_qvalue"])
    for before, params in ((actor_before, algo.loss.actor_network_params),
                           (critic_before, algo.loss.critic_network_params)):
        assert all(not torch.equal(b, p) for b, p in zip(before, params.values(True, True)))


# ---------------------------------------------------------------- per-agent values (algo.value)
N, OBS, ACTIONS = 3, 6, 5


def synthetic_batch(E=2, T=7, seed=0):
    """A batch [E, T] with per-agent rewards that differ, a truncation in env 0 (t=2: done, not
    terminated: bootstrap from V(o')), a termination in env 1 (t=4: no bootstrap) and the batch end (t=T-1)
    cutting both recursions (bootstrapped)."""
    from tensordict import TensorDict

    g = torch.Generator().manual_seed(seed)
    done = torch.zeros(E, T, 1, dtype=torch.bool)
    terminated = torch.zeros(E, T, 1, dtype=torch.bool)
    done[0, 2] = True
    done[1, 4] = terminated[1, 4] = True
    agents = lambda obs, **kw: TensorDict({"observation": obs, **kw}, batch_size=[E, T, N])  # noqa: E731
    reward = torch.randn(E, T, N, 1, generator=g) + torch.tensor([-2.0, 0.0, 3.0]).view(1, 1, N, 1)
    return TensorDict({
        "agents": agents(torch.randn(E, T, N, OBS, generator=g)),
        "done": torch.zeros(E, T, 1, dtype=torch.bool), "terminated": torch.zeros(E, T, 1, dtype=torch.bool),
        "next": TensorDict({"agents": agents(torch.randn(E, T, N, OBS, generator=g), reward=reward),
                            "done": done, "terminated": terminated, "truncated": done & ~terminated},
                           batch_size=[E, T]),
    }, batch_size=[E, T])


def torch_gae(reward, value, next_value, done, terminated, gamma, lmbda):
    """Plain-torch GAE per agent over [E, T, n]: delta_t = r_t + gamma (1 - term_t) V'(t) - V_t,
    A_t = delta_t + gamma lmbda (1 - done_t) A_{t+1}; the batch end cuts the recursion (A_T = 0)."""
    E, T, n = reward.shape
    adv = torch.zeros(E, T, n)
    running = torch.zeros(E, n)
    for t in reversed(range(T)):
        not_done = torch.zeros(E, 1) if t == T - 1 else 1.0 - done[:, t].float()
        delta = reward[:, t] + gamma * (1.0 - terminated[:, t].float()) * next_value[:, t] - value[:, t]
        running = delta + gamma * lmbda * not_done * running
        adv[:, t] = running
    return adv


def critic_values(algo, td):
    with torch.no_grad():
        return algo.loss.critic_network(td.select(("agents", "observation")).clone())["agents", "state_value"]


@pytest.mark.parametrize("share_params", [True, False])
def test_per_agent_values_fit_each_agents_own_constant_return(share_params):
    """Fitted (through MAPPOLoss's own critic loss) on returns that are a different constant per agent,
    each agent's value converges to its own constant. One value shared by all agents cannot: the old
    critic (MultiAgentMLP(centralized=True, share_params=True)) settles on one compromise, 0.0 here under
    the loss's smooth-L1, 2 and 3 away from agents 0 and 2."""
    from tensordict import TensorDict

    torch.manual_seed(0)
    algo = Mappo(MappoConfig(hidden=16, value="per_agent", share_params=share_params), N, OBS, ACTIONS)
    constants = torch.tensor([-2.0, 0.0, 3.0])
    B = 128
    td = TensorDict({"agents": TensorDict({"observation": torch.randn(B, N, OBS)}, batch_size=[B, N]),
                     "value_target": constants.view(1, N, 1).expand(B, N, 1).clone()}, batch_size=[B])
    params = list(algo.loss.critic_network_params.values(True, True))
    optimiser = torch.optim.Adam(params, lr=1e-2)
    for _ in range(300):
        loss = algo.loss.loss_critic(td)[0].mean()
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
    values = critic_values(algo, td).squeeze(-1)  # [B, n]
    torch.testing.assert_close(values.mean(0), constants, atol=0.05, rtol=0)
    assert float((values - constants).abs().max()) < 0.2


def test_team_value_is_one_value_for_all_agents():
    algo = Mappo(MappoConfig(hidden=16, value="team"), N, OBS, ACTIONS)
    values = critic_values(algo, synthetic_batch())
    torch.testing.assert_close(values, values[..., :1, :].expand_as(values), atol=0, rtol=0)


@pytest.mark.parametrize("value", ["per_agent", "team"])
def test_gae_uses_each_agents_own_reward_and_value(value):
    """MAPPO's advantages and value targets equal a plain-torch GAE per agent on (per_agent) agent i's own
    reward and own value V_i, or (team) the agents' mean reward and the one team value: gamma, lambda,
    bootstrap at the truncation and at the batch end, none at the termination."""
    torch.manual_seed(0)
    gamma, lmbda = 0.9, 0.8
    algo = Mappo(MappoConfig(hidden=16, gamma=gamma, gae_lambda=lmbda, value=value), N, OBS, ACTIONS)
    data = synthetic_batch()
    value_now = critic_values(algo, data).squeeze(-1)  # [E, T, n]
    value_next = critic_values(algo, data["next"]).squeeze(-1)
    reward = data["next", "agents", "reward"].squeeze(-1)  # [E, T, n], differs per agent
    if value == "team":
        reward = reward.mean(-1, keepdim=True).expand_as(reward)
    else:  # one value per agent: they differ (a shared value would make these equal)
        assert float((value_now[..., 1:] - value_now[..., :1]).abs().min()) > 1e-4
    expected = torch_gae(reward, value_now, value_next, data["next", "done"], data["next", "terminated"],
                         gamma, lmbda)
    algo.advantages(data)
    torch.testing.assert_close(data["advantage"].squeeze(-1), expected, atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(data["value_target"].squeeze(-1), expected + value_now, atol=1e-5, rtol=1e-5)
    if value == "team":  # every agent gets the team advantage
        torch.testing.assert_close(expected, expected[..., :1].expand_as(expected), atol=0, rtol=0)
    else:
        assert float((expected[..., 1:] - expected[..., :1]).abs().min()) > 1e-4


@pytest.mark.parametrize("value", ["per_agent", "team"])
def test_update_reports_advantage_and_value_diagnostics(value):
    """advantage_abs / advantage_std are |A| and std(A) before normalisation, value_mean and target_mean
    the mean predicted value and value target of the batch, as computed before the update."""
    torch.manual_seed(0)
    algo = Mappo(MappoConfig(hidden=16, epochs=1, minibatches=1, value=value), 3, 18, 5)
    data = rollout(algo)
    before = data.clone()
    algo.advantages(before)
    values = critic_values(algo, before)
    out = algo.update(data)
    A = before["advantage"]
    for key, expected in (("advantage", A.mean()), ("advantage_abs", A.abs().mean()),
                          ("advantage_std", A.std()), ("value_mean", values.mean()),
                          ("target_mean", before["value_target"].mean())):
        torch.testing.assert_close(out[key], expected, atol=1e-5, rtol=1e-5, msg=key)
    assert float(out["advantage_std"]) > 0


def test_value_mode_is_validated():
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "train"))
    from test_app import compose_cfg

    from torchrl_damac.train.app import to_run_config

    message = "config algo.value='shared' is not allowed: per_agent or team"
    with pytest.raises(ValueError, match=message):
        Mappo(MappoConfig(value="shared"), N, OBS, ACTIONS)
    with pytest.raises(ValueError, match=message):
        to_run_config(compose_cfg(["algo=mappo", "algo.value=shared"]))
    assert to_run_config(compose_cfg(["algo=mappo"])).algo.value == MappoConfig().value
