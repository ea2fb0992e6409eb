"""MAPPO through TorchRL's MAPPOLoss: its advantages equal GAE computed by hand on our environment's
rollout, its value network is centralised, and one update moves both networks."""
from __future__ import annotations

import numpy as np
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_damac import make_env
from torchrl_damac.algorithms import Mappo, MappoConfig


def rollout(algo, steps=12, num_envs=3, seed=0):
    env = make_env("bottleneck", num_envs=num_envs, seed=seed, domain_knowledge=True, max_steps=8)
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        return env.rollout(steps, algo.actor, break_when_any_done=False, auto_reset=True)


def gae_by_hand(values, next_values, rewards, done, terminated, gamma, lmbda):
    """delta_t = r_t + gamma (1 - term_t) V(s_{t+1}) - V(s_t); A_t = delta_t + gamma lmbda (1 - done_t) A_{t+1}."""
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
    for before, params in ((actor_before, algo.loss.actor_network_params), (critic_before, algo.loss.critic_network_params)):
        assert all(not torch.equal(b, p) for b, p in zip(before, params.values(True, True)))
