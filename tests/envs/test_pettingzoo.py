"""The PettingZoo ``ParallelEnv`` view: PettingZoo's own test suites, determinism, agreement with the
TorchRL env, and TorchRL's ``PettingZooWrapper`` over it."""
import numpy as np
import pytest
from envs_helpers import action_td
from pettingzoo.test import (
    api_test,
    max_cycles_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
    seed_test,
)
from pettingzoo.utils.conversions import parallel_to_aec
from torchrl.envs.libs.pettingzoo import PettingZooWrapper
from torchrl.envs.utils import MarlGroupMapType, check_env_specs

import torchrl_damac.envs.pettingzoo as pz_module
from torchrl_damac import make_env
from torchrl_damac.envs.pettingzoo import NavigationParallelEnv, make_parallel_env

SCENARIO_NAMES = ["bottleneck", "crossing_corridor"]
pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")  # PettingZoo's advice on infinite Box bounds


@pytest.mark.slow  # PettingZoo's API test, many steps
@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_parallel_api_test(name):
    parallel_api_test(make_parallel_env(name, seed=0), num_cycles=1000)


@pytest.mark.slow  # PettingZoo's seed test, many steps
@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_parallel_seed_test(name):
    parallel_seed_test(lambda: make_parallel_env(name))


@pytest.mark.slow  # PettingZoo's API and seed tests, many steps
@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_aec_api_and_seed_tests(name):
    api_test(parallel_to_aec(make_parallel_env(name, seed=0)), num_cycles=1000)
    seed_test(lambda: parallel_to_aec(make_parallel_env(name)))


def test_render_test():
    # render_test first builds an env with render_mode="human" only to read metadata["render_modes"],
    # then renders in every listed mode; we list only "rgb_array" and refuse "human", so map it to None.
    def env_fn(render_mode=None):
        mode = None if render_mode == "human" else render_mode
        return parallel_to_aec(make_parallel_env("bottleneck", render_mode=mode))

    render_test(env_fn)


def test_max_cycles_test():
    max_cycles_test(pz_module)  # module-level parallel_env(max_cycles=...) and env(max_cycles=...)


def seeded_actions(env, steps, seed):
    rng = np.random.default_rng(seed)
    return rng.integers(0, 5, size=(steps, len(env.possible_agents)))


def play(env, actions, seed):
    """Observations ``[T, n, obs_dim]`` of a run from ``reset(seed)``; unseeded resets at each truncation."""
    obs, _ = env.reset(seed=seed)
    out = []
    for act in actions:
        if not env.agents:
            obs, _ = env.reset()
        obs, rewards, terms, truncs, infos = env.step(dict(zip(env.possible_agents, act.tolist())))
        out.append(np.stack([obs[a] for a in env.possible_agents]))
        assert not any(terms.values())
    return np.stack(out)


@pytest.mark.slow  # many steps, twice
@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_multi_step_determinism(name):
    """Same seed, same actions: identical observations over 150 steps and two episode boundaries."""
    env = make_parallel_env(name, max_steps=60)
    actions = seeded_actions(env, 150, seed=0)
    first = play(env, actions, seed=3)
    second = play(make_parallel_env(name, max_steps=60), actions, seed=3)
    assert np.array_equal(first, second)
    other = play(make_parallel_env(name, max_steps=60), actions, seed=4)
    assert not np.allclose(first, other)


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_same_physics_as_the_torchrl_env(name):
    """``make_parallel_env(s, seed=k)`` and ``make_env(s, num_envs=1, seed=k)`` give the same episode."""
    par = make_parallel_env(name, seed=11)
    actions = seeded_actions(par, 100, seed=1)
    ours = play(par, actions, seed=None)
    env = make_env(name, num_envs=1, seed=11)
    env.reset()
    ref = []
    for act in actions:
        ref.append(env.step(action_td(np.asarray(act)[None]))["next", "agents", "observation"][0].numpy())
    np.testing.assert_array_equal(ours, np.stack(ref))


def test_spaces_rewards_truncations_and_state():
    env = make_parallel_env("bottleneck", seed=0, max_steps=30)
    assert env.possible_agents == ["agent_0", "agent_1", "agent_2"]
    assert env.metadata["render_modes"] == ["rgb_array"] and env.metadata["is_parallelizable"]
    assert env.observation_space("agent_1") is env.observation_space("agent_1")
    assert env.action_space("agent_1") is env.action_space("agent_1") and env.action_space("agent_1").n == 5
    obs, infos = env.reset(seed=2)
    rng = np.random.default_rng(0)
    for t in range(1, 31):
        for a in env.agents:
            assert obs[a].dtype == np.float32 and env.observation_space(a).contains(obs[a]), (t, a)
        state = env.state()
        assert env.state_space.contains(state)
        # state = [positions, velocities, goals]; infos carry position and goal
        positions, velocities, goals = state.reshape(3, 3, 2)
        np.testing.assert_array_equal(positions, np.stack([infos[a]["position"] for a in env.agents]))
        np.testing.assert_array_equal(velocities, np.stack([obs[a][0:2] for a in env.agents]))
        np.testing.assert_array_equal(goals, np.stack([infos[a]["goal"] for a in env.agents]))
        obs, rewards, terms, truncs, infos = env.step({a: int(rng.integers(5)) for a in env.agents})
        assert all(isinstance(r, float) for r in rewards.values())
        assert not any(terms.values())
        assert all(v == (t == 30) for v in truncs.values()), t
        # the reward is the env's: -0.1 distance - collisions + #at goal (no agent is at its goal yet here)
        for i, a in enumerate(env.possible_agents):
            dist = np.linalg.norm(infos[a]["position"] - infos[a]["goal"])
            assert rewards[a] <= -0.1 * dist + 1e-5
    assert env.agents == []


def test_render_rgb_array():
    env = make_parallel_env("bottleneck", seed=0, render_mode="rgb_array")
    env.reset()
    frame = env.render()
    assert isinstance(frame, np.ndarray) and frame.dtype == np.uint8
    assert frame.ndim == 3 and frame.shape[2] == 3
    for _ in range(5):
        env.step({a: 2 for a in env.agents})
    assert not np.array_equal(env.render(), frame)  # the agents moved
    with pytest.warns(UserWarning, match="without a render_mode"):
        assert make_parallel_env("bottleneck", seed=0).render() is None


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_torchrl_pettingzoo_wrapper(name):
    par = make_parallel_env(name, seed=0, max_steps=20)
    n = par.scenario.n_agents
    env = PettingZooWrapper(par, group_map=MarlGroupMapType.ALL_IN_ONE_GROUP, return_state=True)
    assert list(env.group_map) == ["agents"]
    check_env_specs(env, seed=0)
    rollout = env.rollout(45, break_when_any_done=False)  # crosses two truncations and auto-resets
    assert rollout["agents", "observation"].shape == (45, n, par.observation_space("agent_0").shape[0])
    assert rollout["next", "agents", "reward"].shape == (45, n, 1)
    assert rollout["next", "state"].shape == (45, 6 * n)
    truncated = rollout["next", "truncated"][:, 0]
    assert truncated.nonzero().flatten().tolist() == [19, 39]
    assert not rollout["next", "terminated"].any()


def test_factory_returns_the_view():
    import torchrl_damac

    assert torchrl_damac.make_parallel_env is make_parallel_env  # the public contract's name
    assert isinstance(make_parallel_env("bottleneck"), NavigationParallelEnv)
    assert pz_module.parallel_env(max_cycles=7).scenario.max_steps == 7
    assert pz_module.parallel_env("crossing_corridor").scenario.n_agents == 6
