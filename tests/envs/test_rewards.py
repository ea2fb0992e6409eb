"""Each reward clause on hand-placed states (paper section V-A), and an episode return by hand.

``r_i = -w_d ||p_i - g_i|| - w_c #{j != i: ||p_i - p_j|| < 2 r} + w_g #{j: ||p_j - g_j|| < goal_radius}``

The states are injected with ``set_state`` and advanced by one no-op step at zero velocity in the
position-first order, which leaves every centre where it was placed (``p += v dt`` with ``v = 0``),
so the reward is the reward of the hand-placed state.
"""
import numpy as np
import pytest
import torch
from envs_helpers import action_td

from torchrl_damac import make_env

# Bottleneck: 3 agents, radius 0.075 (collision below 0.15), goal radius 0.1. Upper free area:
# x in [-1.375, 1.375], y in [0.125, 1.375]; lower: y in [-1.375, -0.375].


def reward_of(pos, goal, **overrides):
    """Per-agent reward ``[n]`` of one hand-placed bottleneck state (float64)."""
    env = make_env("bottleneck", num_envs=1, seed=0, dtype=torch.float64, integrator="position_first",
                   **overrides)
    env.reset()
    env.set_state(torch.tensor([pos], dtype=torch.float64), torch.zeros(1, 3, 2, dtype=torch.float64),
                  torch.tensor([goal], dtype=torch.float64))
    out = env.step(action_td(torch.zeros(1, 3, dtype=torch.int64)))["next"]
    np.testing.assert_allclose(out["agents", "position"][0].numpy(), pos, atol=1e-12)  # nobody moved
    return out["agents", "reward"][0, :, 0].numpy()


FAR = [[-1.0, 1.0], [0.0, 1.0], [1.0, 1.0]]  # pairwise 1.0 apart: no collision


def test_distance_penalty():
    goal = [[-1.0, 0.5], [0.6, 0.2], [1.0, -1.0]]  # distances 0.5, 1.0, 2.0, nobody at its goal
    np.testing.assert_allclose(reward_of(FAR, goal), [-0.05, -0.1, -0.2], atol=1e-12)
    weighted = reward_of(FAR, goal, reward={"distance": 0.4})
    np.testing.assert_allclose(weighted, [-0.2, -0.4, -0.8], atol=1e-12)


def test_collision_penalty_counts_each_other_agent_closer_than_two_radii():
    goal = [[p[0], p[1] - 0.5] for p in FAR]  # every agent 0.5 from its goal: -0.05 each
    base = -0.05
    # agents 0 and 1 at distance 0.149 (< 0.15): both penalised once; agent 2 alone
    pos = [[0.0, 1.0], [0.149, 1.0], [1.0, 1.0]]
    goal = [[p[0], p[1] - 0.5] for p in pos]
    np.testing.assert_allclose(reward_of(pos, goal), [base - 1, base - 1, base], atol=1e-12)
    # 0.151 apart: no contact counted
    pos = [[0.0, 1.0], [0.151, 1.0], [1.0, 1.0]]
    goal = [[p[0], p[1] - 0.5] for p in pos]
    np.testing.assert_allclose(reward_of(pos, goal), [base, base, base], atol=1e-12)
    # a chain 0 - 1 - 2 with 0.1 spacing: 0 and 2 are 0.2 apart, so 1 touches two agents
    pos = [[0.0, 1.0], [0.1, 1.0], [0.2, 1.0]]
    goal = [[p[0], p[1] - 0.5] for p in pos]
    np.testing.assert_allclose(reward_of(pos, goal), [base - 1, base - 2, base - 1], atol=1e-12)
    # all three within 0.15 of each other: two contacts each; weight 2.5
    pos = [[0.0, 1.0], [0.1, 1.0], [0.05, 1.07]]
    goal = [[p[0], p[1] - 0.5] for p in pos]
    np.testing.assert_allclose(reward_of(pos, goal, reward={"collision": 2.5}), [base - 5] * 3, atol=1e-12)


def test_at_goal_reward_goes_to_all_agents_once_per_agent_at_goal():
    # agent 0 at 0.05 from its goal (inside goal radius 0.1), the others 0.5 away
    goal = [[-1.0, 0.95], [0.0, 0.5], [1.0, 0.5]]
    np.testing.assert_allclose(reward_of(FAR, goal), [-0.005 + 1, -0.05 + 1, -0.05 + 1], atol=1e-12)
    # agents 0 and 2 at their goals: every agent gets +2
    goal = [[-1.0, 0.95], [0.0, 0.5], [1.0, 1.0]]
    np.testing.assert_allclose(reward_of(FAR, goal), [-0.005 + 2, -0.05 + 2, 0.0 + 2], atol=1e-12)
    # 0.11 away is not at the goal
    goal = [[-1.0, 0.89], [0.0, 0.5], [1.0, 0.5]]
    np.testing.assert_allclose(reward_of(FAR, goal), [-0.011, -0.05, -0.05], atol=1e-12)
    # all three at their goals, weight 3: +9 each
    np.testing.assert_allclose(reward_of(FAR, FAR, reward={"at_goal": 3.0}), [9.0] * 3, atol=1e-12)


def test_episode_return_hand_computed():
    """Three steps; the paper's return sums the rewards over agents and steps.

    Agent 0 starts at (-1.0, 0.8) with v = (1, 0) toward its goal 0.3 to the right; with no-op
    actions and position-first integration it moves 0.1, 0.075, 0.05625 (damping 0.75), so its
    distances after the steps are 0.2, 0.125, 0.06875 (at its goal after step 3). Agent 1 rests on
    its goal; agent 2 rests 1.0 from its goal. Per step: sum_i r_i = -0.1 sum_i d_i + 3 * #at_goal.
    """
    env = make_env("bottleneck", num_envs=1, seed=0, dtype=torch.float64, integrator="position_first",
                   max_steps=3)
    env.reset()
    pos = torch.tensor([[[-1.0, 0.8], [0.0, 0.8], [1.0, 1.0]]], dtype=torch.float64)
    vel = torch.tensor([[[1.0, 0.0], [0.0, 0.0], [0.0, 0.0]]], dtype=torch.float64)
    goal = torch.tensor([[[-0.7, 0.8], [0.0, 0.8], [0.4, 0.2]]], dtype=torch.float64)
    env.set_state(pos, vel, goal, steps=torch.zeros(1))
    td = env.observation_now()
    total, done = 0.0, False
    while not done:
        td["agents", "action"] = torch.zeros(1, 3, dtype=torch.int64)
        td = env.step(td)["next"]
        total += td["agents", "reward"].sum().item()
        done = bool(td["done"].item())
    per_step = [
        -0.1 * (0.2 + 0 + 1.0) + 3 * 1,
        -0.1 * (0.125 + 0 + 1.0) + 3 * 1,
        -0.1 * (0.06875 + 0 + 1.0) + 3 * 2,
    ]
    assert total == pytest.approx(sum(per_step), abs=1e-12)
    assert sum(per_step) == pytest.approx(11.660625, abs=1e-12)
