"""Bad input gets a clear error naming the bad value and what is allowed."""
import re

import numpy as np
import pytest
import torch
from envs_helpers import action_td

from torchrl_damac import Scenario, get_scenario, make_env
from torchrl_damac.envs import Route
from torchrl_damac.envs.pettingzoo import make_parallel_env


def step_with(env, action):
    """Call ``env.step`` with ``("agents", "action")`` set to ``action`` (any shape or dtype)."""
    env.reset()
    return env.step(action_td(action))


def test_unknown_scenario_name_lists_known_ones():
    with pytest.raises(ValueError, match=r"unknown scenario 'corridor'.*bottleneck.*crossing_corridor"):
        make_env("corridor")
    with pytest.raises(ValueError, match=r"unknown scenario 'corridor'.*bottleneck.*crossing_corridor"):
        get_scenario("corridor")


@pytest.mark.parametrize("num_envs", [0, -1, 2.5, True])
def test_num_envs_must_be_a_positive_integer(num_envs):
    message = rf"num_envs must be an integer >= 1, got {re.escape(repr(num_envs))}"
    with pytest.raises(ValueError, match=message):
        make_env("bottleneck", num_envs=num_envs)


@pytest.mark.parametrize("bad", [5, -1, 17])
def test_action_out_of_range(bad):
    env = make_env("bottleneck", num_envs=2, seed=0)
    action = torch.zeros(2, 3, dtype=torch.int64)
    action[1, 2] = bad
    with pytest.raises(ValueError, match=rf"action {bad} is out of range.*\[0, 5\)"):
        step_with(env, action)


@pytest.mark.parametrize("shape", [(2, 4), (2, 2), (2, 3, 1), (2, 3, 5)])
def test_action_of_wrong_shape(shape):
    env = make_env("bottleneck", num_envs=2, seed=0)
    with pytest.raises(ValueError, match=rf"must have shape \[2, 3\].*got {re.escape(str(list(shape)))}"):
        step_with(env, torch.zeros(shape, dtype=torch.int64))


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64, torch.bool])
def test_action_of_wrong_dtype(dtype):
    env = make_env("bottleneck", num_envs=2, seed=0)
    with pytest.raises(TypeError, match=rf"integer action indices.*got dtype {re.escape(str(dtype))}"):
        step_with(env, torch.zeros(2, 3, dtype=dtype))


@pytest.mark.parametrize("kind", ["spawn", "goal"])
def test_spawn_or_goal_area_inside_a_wall(kind):
    inside = ((0.2, -0.2, 0.6, 0.2),)  # overlaps the wall (0.5, -1, 1, 1)
    free = ((-1.5, -1.5, -1.0, -1.0),)
    route = Route(spawn=inside, goal=free) if kind == "spawn" else Route(spawn=free, goal=inside)
    with pytest.raises(ValueError, match=rf"{kind} area box \(0.2, -0.2, 0.6, 0.2\) lies inside wall 0"):
        Scenario(name="bad", bounds=(-2.0, -2.0, 2.0, 2.0), wall_boxes=((0.5, -1.0, 1.0, 1.0),), n_agents=2,
                 agent_radius=0.05, routes=(route,), max_steps=10)


def test_area_outside_bounds_or_smaller_than_an_agent():
    kw = dict(name="bad", bounds=(-2.0, -2.0, 2.0, 2.0), wall_boxes=(), n_agents=2, agent_radius=0.05,
              max_steps=10)
    free = ((-1.5, -1.5, -1.0, -1.0),)
    with pytest.raises(ValueError, match=r"goal area box \(1.5, 1.5, 2.5, 2.5\) reaches outside the world"):
        Scenario(routes=(Route(spawn=free, goal=((1.5, 1.5, 2.5, 2.5),)),), **kw)
    with pytest.raises(ValueError, match=r"spawn area box \(0.0, 0.0, 0.05, 0.5\) is smaller than an agent"):
        Scenario(routes=(Route(spawn=((0.0, 0.0, 0.05, 0.5),), goal=free),), **kw)


def test_ascii_map_errors():
    kw = dict(routes=[("S", "G")], n_agents=1, agent_radius=0.05, max_steps=10)
    with pytest.raises(ValueError, match="has no free cell"):
        Scenario.from_ascii("walls_only", ["###", "###"], **kw)
    with pytest.raises(ValueError, match=r"rows of unequal length \[4, 3, 4\]"):
        Scenario.from_ascii("ragged", ["#SG#", "#.#", "####"], **kw)
    with pytest.raises(ValueError, match=r"unknown character '\?' at row 1, column 2"):
        Scenario.from_ascii("odd", ["#####", "#S?G#", "#####"], **kw)
    with pytest.raises(ValueError, match=r"names area 'G', but the map has areas \['S'\]"):
        Scenario.from_ascii("no_goal", ["####", "#SS#", "####"], **kw)


@pytest.mark.parametrize("bad", [0, -0.25, float("nan"), float("inf")])
def test_ascii_map_cell_size_is_named(bad):
    with pytest.raises(ValueError, match=r"cell_size=.* is not allowed: the side of one map character must "
                                         r"be a finite number > 0"):
        Scenario.from_ascii("room", ["####", "#SG#", "####"], routes=[("S", "G")], n_agents=1,
                            agent_radius=0.05, max_steps=10, cell_size=bad)


def test_unknown_options():
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['speed'\] for make_env"):
        make_env("bottleneck", speed=3)
    with pytest.raises(ValueError, match=r"unknown scenario option\(s\) \['agents'\]"):
        get_scenario("bottleneck", agents=3)
    with pytest.raises(ValueError, match=r"unknown integrator 'rk4'.*velocity_first.*position_first"):
        make_env("bottleneck", integrator="rk4")
    with pytest.raises(ValueError, match=r"dtype must be torch.float32 or torch.float64, got torch.float16"):
        make_env("bottleneck", dtype=torch.float16)
    with pytest.raises(ValueError, match=r"render mode 'human' is not supported"):
        make_env("bottleneck").render(mode="human")


# ------------------------------------------------------------------------------ PettingZoo view
@pytest.fixture
def par_env():
    env = make_parallel_env("bottleneck", seed=0)
    env.reset()
    return env


def test_parallel_env_bad_actions(par_env):
    good = {a: 0 for a in par_env.agents}
    with pytest.raises(ValueError, match=r"action 5 of agent_1 is out of range.*\[0, 5\)"):
        par_env.step({**good, "agent_1": 5})
    with pytest.raises(ValueError, match=r"action -1 of agent_0 is out of range"):
        par_env.step({**good, "agent_0": np.int64(-1)})
    with pytest.raises(TypeError, match=r"action of agent_2 must be an integer in \[0, 5\), got 2.0"):
        par_env.step({**good, "agent_2": 2.0})
    with pytest.raises(TypeError, match=r"action of agent_2 must be an integer.*got array"):
        par_env.step({**good, "agent_2": np.array([1, 2])})
    with pytest.raises(TypeError, match=r"action of agent_0 must be an integer.*got True"):
        par_env.step({**good, "agent_0": True})
    with pytest.raises(ValueError, match=r"actions are missing for agent\(s\) \['agent_2'\]"):
        par_env.step({"agent_0": 0, "agent_1": 0})
    with pytest.raises(ValueError, match=r"unknown agent\(s\) \['agent_7'\]"):
        par_env.step({**good, "agent_7": 0})
    with pytest.raises(TypeError, match=r"actions must be a dict \{agent: action\}, got list"):
        par_env.step([0, 0, 0])
    # accepted forms: Python and NumPy integers, 0-d arrays and tensors
    par_env.step({"agent_0": 1, "agent_1": np.int32(2), "agent_2": np.array(3)})
    par_env.step({"agent_0": torch.tensor(4), "agent_1": np.uint8(0), "agent_2": 0})


def test_parallel_env_bad_construction_and_use():
    with pytest.raises(ValueError, match=r"render_mode 'human' is not supported; allowed are None and \["):
        make_parallel_env("bottleneck", render_mode="human")
    with pytest.raises(ValueError, match=r"option 'num_envs' is not available for the PettingZoo view"):
        make_parallel_env("bottleneck", num_envs=4)
    with pytest.raises(ValueError, match=r"unknown scenario 'maze'"):
        make_parallel_env("maze")
    env = make_parallel_env("bottleneck", seed=0)
    with pytest.raises(ValueError, match=r"unknown agent 'agent_3'; the agents are \['agent_0', 'agent_1'"):
        env.observation_space("agent_3")
    with pytest.raises(RuntimeError, match=r"call reset\(\) first"):
        env.step({a: 0 for a in env.possible_agents})
    env = make_parallel_env("bottleneck", seed=0, max_steps=2)
    env.reset()
    for _ in range(2):
        env.step({a: 0 for a in env.agents})
    assert env.agents == []
    with pytest.raises(RuntimeError, match=r"episode is over.*call reset\(\) first"):
        env.step({})
