"""The env's TorchRL contract: specs, keys, shapes, dtypes, the episode limit and the observation layout."""
import math

import numpy as np
import pytest
import torch
from envs_oracles import np_ray_ranges
from torchrl.data import Categorical
from torchrl.envs.utils import check_env_specs

from torchrl_damac import Scenario, get_scenario, make_env
from torchrl_damac.envs import Route

SCENARIO_NAMES = ["bottleneck", "crossing_corridor"]


@pytest.mark.parametrize("name", SCENARIO_NAMES)
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("num_envs", [1, 3, 16])
def test_check_env_specs(name, dtype, num_envs):
    env = make_env(name, num_envs=num_envs, seed=0, dtype=dtype)
    check_env_specs(env, seed=1)


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_check_env_specs_position_first(name):
    check_env_specs(make_env(name, num_envs=3, seed=0, integrator="position_first"), seed=1)


@pytest.mark.parametrize("name,n_agents", [("bottleneck", 3), ("crossing_corridor", 6)])
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_keys_shapes_and_dtypes(name, n_agents, dtype):
    B, n_rays = 4, 8
    env = make_env(name, num_envs=B, seed=0, dtype=dtype, n_rays=n_rays)
    obs_dim = 6 + 2 * (n_agents - 1) + n_rays
    assert isinstance(env.scenario, Scenario) and env.scenario.name == name
    assert env.scenario.n_agents == n_agents
    walls = env.scenario.walls
    assert walls.dtype == torch.float32 and walls.ndim == 2 and walls.shape[1] == 4 and walls.shape[0] > 0
    assert (walls[:, 2] > walls[:, 0]).all() and (walls[:, 3] > walls[:, 1]).all()
    assert isinstance(env.scenario.agent_radius, float)

    action_spec = env.full_action_spec["agents", "action"]
    assert isinstance(action_spec, Categorical) and action_spec.n == 5
    assert action_spec.shape == (B, n_agents) and action_spec.dtype == torch.int64

    td = env.reset()
    assert td["agents", "observation"].shape == (B, n_agents, obs_dim)
    assert td["agents", "observation"].dtype == dtype
    for key in ("position", "goal"):
        assert td["agents", key].shape == (B, n_agents, 2) and td["agents", key].dtype == dtype
    for key in ("done", "terminated", "truncated"):
        assert td[key].shape == (B, 1) and td[key].dtype == torch.bool and not td[key].any()

    td["agents", "action"] = env.full_action_spec["agents", "action"].rand()
    nxt = env.step(td)["next"]
    assert nxt["agents", "reward"].shape == (B, n_agents, 1) and nxt["agents", "reward"].dtype == dtype
    assert nxt["agents", "observation"].shape == (B, n_agents, obs_dim)


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_episode_limit_is_truncated_never_terminated(name):
    max_steps = 5
    env = make_env(name, num_envs=2, seed=0, max_steps=max_steps)
    assert env.scenario.max_steps == max_steps
    td = env.reset()
    first_start = td["agents", "position"].clone()
    for t in range(1, 2 * max_steps + 1):
        td["agents", "action"] = torch.zeros(2, env.scenario.n_agents, dtype=torch.int64)
        out, td = env.step_and_maybe_reset(td)
        nxt = out["next"]
        limit = t % max_steps == 0
        assert bool(nxt["truncated"].all()) == limit and bool(nxt["truncated"].any()) == limit, t
        assert not nxt["terminated"].any()
        assert torch.equal(nxt["done"], nxt["truncated"])
        if t == max_steps:  # the auto-reset drew a new episode
            assert not torch.allclose(td["agents", "position"], first_start)


def test_paper_episode_lengths_and_agent_counts():
    """Paper section V-A: Crossing Corridor 6 agents and 400 steps, Bottleneck 3 agents and 200 steps."""
    cc, bn = get_scenario("crossing_corridor"), get_scenario("bottleneck")
    assert (cc.n_agents, cc.max_steps) == (6, 400)
    assert (bn.n_agents, bn.max_steps) == (3, 200)


def test_observation_layout_hand_computed():
    """Bottleneck (13 x 13 cells of 0.25 centred on the origin), three hand-placed agents.

    Agent 0 at (-1.0, 0.6): the left wall's face is at x = -1.375, the top wall's at y = 1.375, the
    middle wall's top at y = 0.125 (it spans x in [-1.625, -0.125] left of the opening).
    """
    env = make_env("bottleneck", num_envs=1, seed=0, dtype=torch.float64, n_rays=8, sensor_range=1.0)
    pos = torch.tensor([[[-1.0, 0.6], [0.5, 1.0], [0.0, -1.0]]], dtype=torch.float64)
    vel = torch.tensor([[[0.3, -0.2], [0.0, 0.1], [-1.0, 0.0]]], dtype=torch.float64)
    goal = torch.tensor([[[0.2, -0.9], [0.5, 1.0], [1.0, -1.2]]], dtype=torch.float64)
    env.set_state(pos, vel, goal)
    obs = env.observation_now()["agents", "observation"][0]  # [3, 18]
    o = obs[0]
    np.testing.assert_allclose(o[0:2], [0.3, -0.2])  # own velocity
    np.testing.assert_allclose(o[2:4], [-1.0, 0.6])  # own position
    np.testing.assert_allclose(o[4:6], [1.2, -1.5])  # goal - position
    np.testing.assert_allclose(o[6:8], [1.5, 0.4])  # agent 1 - agent 0
    np.testing.assert_allclose(o[8:10], [1.0, -1.6])  # agent 2 - agent 0
    np.testing.assert_allclose(obs[1, 6:10], [-1.5, -0.4, -0.5, -2.0])  # agent 1 sees agents 0 then 2
    np.testing.assert_allclose(obs[2, 6:10], [-1.0, 1.6, 0.5, 2.0])  # agent 2 sees agents 0 then 1
    # 8 rays counter-clockwise from +x; ranges capped at sensor_range = 1 (readings are range / 1)
    diag = math.sqrt(2)
    expected = [1.0, 1.0, 0.775, 0.375 * diag, 0.375, 0.375 * diag, 0.475, 0.475 * diag]
    np.testing.assert_allclose(o[10:18], expected, atol=0.03)  # the range table's raster is 0.02

    short = make_env("bottleneck", num_envs=1, seed=0, dtype=torch.float64, n_rays=8, sensor_range=0.5)
    short.set_state(pos, vel, goal)
    readings = short.observation_now()["agents", "observation"][0, 0, 10:18]
    np.testing.assert_allclose(readings, [1, 1, 1, 1, 0.75, 1, 0.95, 1], atol=0.06)  # range / 0.5, capped


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_wall_ranges_match_numpy_ray_cast(name):
    """At random spawn points, the sensed ranges agree with an exact numpy ray cast up to the raster."""
    env = make_env(name, num_envs=64, seed=3, dtype=torch.float64, n_rays=8, sensor_range=1.0)
    td = env.reset()
    n = env.scenario.n_agents
    pos = td["agents", "position"].reshape(-1, 2).numpy()
    readings = td["agents", "observation"][..., 6 + 2 * (n - 1):].reshape(-1, 8).numpy()
    angles = np.arange(8) * 2 * np.pi / 8
    dirs = np.round(np.stack([np.cos(angles), np.sin(angles)], -1), 15)
    boxes = env.scenario.solid_boxes.double().numpy()
    exact = np.stack([np_ray_ranges(p, boxes, dirs, 1.0) for p in pos])
    err = np.abs(readings - exact)
    assert np.mean(err < 0.03) > 0.99, f"only {np.mean(err < 0.03):.3f} of the readings within 0.03"
    assert np.median(err) < 0.01


def test_no_rays_and_single_agent():
    """Edge cases of the layout: ``n_rays=0`` (obs_dim 6 + 2 (n - 1)) and a one-agent room without walls."""
    env = make_env("bottleneck", num_envs=2, seed=0, n_rays=0)
    assert env.reset()["agents", "observation"].shape == (2, 3, 10)
    check_env_specs(env, seed=0)
    room = ((-0.5, -0.5, 0.5, 0.5),)
    solo = Scenario(name="solo", bounds=(-1.0, -1.0, 1.0, 1.0), wall_boxes=(), n_agents=1, agent_radius=0.05,
                    routes=(Route(spawn=room, goal=room),), max_steps=10)
    env = make_env(solo, num_envs=2, seed=0)
    assert env.reset()["agents", "observation"].shape == (2, 1, 6 + 8)
    check_env_specs(env, seed=0)
