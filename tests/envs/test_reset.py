"""Partial resets through ``"_reset"``: only the masked environments start a new episode."""
import pytest
import torch

from torchrl_damac import make_env

SCENARIO_NAMES = ["bottleneck", "crossing_corridor"]


def in_area(pos, area, radius):
    """Bool ``[...]``: centre ``pos [..., 2]`` inside some box of ``area`` shrunk by the radius."""
    inside = torch.zeros(pos.shape[:-1], dtype=torch.bool)
    for x0, y0, x1, y1 in area:
        inside |= ((pos[..., 0] >= x0 + radius - 1e-6) & (pos[..., 0] <= x1 - radius + 1e-6)
                   & (pos[..., 1] >= y0 + radius - 1e-6) & (pos[..., 1] <= y1 - radius + 1e-6))
    return inside


def assert_fresh_episode(scenario, start, goal):
    """Every agent starts in a route's spawn area and its goal lies in the goal area of the same route."""
    r = scenario.agent_radius
    ok = torch.zeros(start.shape[:-1], dtype=torch.bool)
    for route in scenario.routes:
        ok |= in_area(start, route.spawn, r) & in_area(goal, route.goal, r)
    assert ok.all(), "a start or goal lies outside its route's areas"


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_partial_reset_touches_only_masked_envs(name):
    B, max_steps = 8, 10
    env = make_env(name, num_envs=B, seed=0, max_steps=max_steps)
    scenario, n = env.scenario, env.scenario.n_agents
    gen = torch.Generator().manual_seed(0)
    td = env.reset()
    assert_fresh_episode(scenario, td["agents", "position"], td["agents", "goal"])
    for _ in range(4):
        td["agents", "action"] = torch.randint(0, 5, (B, n), generator=gen)
        td = env.step(td)["next"]
    before = td.clone()

    mask = torch.zeros(B, 1, dtype=torch.bool)
    mask[[1, 4]] = True
    td.set("_reset", mask)
    after = env.reset(td)
    keep, fresh = ~mask[:, 0], mask[:, 0]
    # untouched environments: position, goal, velocity (observation[0:2]) and the whole observation unchanged
    for key in ("position", "goal", "observation"):
        assert torch.equal(after["agents", key][keep], before["agents", key][keep]), key
    # reset environments: a new legal episode at rest
    assert_fresh_episode(scenario, after["agents", "position"][fresh], after["agents", "goal"][fresh])
    assert not torch.allclose(after["agents", "position"][fresh], before["agents", "position"][fresh])
    assert torch.equal(after["agents", "observation"][fresh][..., 0:2], torch.zeros(2, n, 2))
    assert not after["done"].any()

    # step counters: the untouched envs reach max_steps 6 steps later, the reset ones 10 steps later
    # (env.step does not auto-reset, so truncated stays set afterwards)
    td = after.exclude("_reset")
    for t in range(1, max_steps + 1):
        td["agents", "action"] = torch.randint(0, 5, (B, n), generator=gen)
        td = env.step(td)["next"]
        truncated = td["truncated"][:, 0]
        expected = torch.where(keep, torch.tensor(t >= max_steps - 4), torch.tensor(t >= max_steps))
        assert torch.equal(truncated, expected), (t, truncated)


def test_reset_without_mask_resets_all():
    env = make_env("bottleneck", num_envs=4, seed=0)
    td = env.reset()
    for _ in range(3):
        td["agents", "action"] = torch.full((4, 3), 2)
        td = env.step(td)["next"]
    again = env.reset()
    assert not torch.allclose(again["agents", "position"], td["agents", "position"])
    assert torch.equal(again["agents", "observation"][..., 0:2], torch.zeros(4, 3, 2))
    assert_fresh_episode(env.scenario, again["agents", "position"], again["agents", "goal"])
