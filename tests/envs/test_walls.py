"""Walls: the soft wall force against numpy, whole trajectories against mpe2 with numpy walls, and
solidity (no centre ever inside a wall) under agents driven into walls at any speed."""
import dataclasses

import numpy as np
import pytest
import torch
from envs_helpers import run_injected
from envs_oracles import mpe_run, mpe_world, np_wall_force

from torchrl_damac import Scenario, get_scenario, make_env
from torchrl_damac.envs import Route
from torchrl_damac.envs.physics import inside_boxes, wall_contact_forces

SCENARIO_NAMES = ["bottleneck", "crossing_corridor"]


def box_distance(pos, boxes):
    """``[..., W]`` distance from each centre ``pos [..., 2]`` to each box ``[W, 4]`` (0 inside)."""
    p = pos.unsqueeze(-2)
    gap = torch.maximum(boxes[:, :2] - p, p - boxes[:, 2:]).clamp_min(0.0)
    return gap.norm(dim=-1)


def points_near_walls(scenario, n_points, rng):
    """Random points outside every wall, within ``2 r`` of some wall (where the soft force acts)."""
    walls = scenario.walls.double()
    r = scenario.agent_radius
    x0, y0, x1, y1 = scenario.bounds
    pts = []
    while sum(len(p) for p in pts) < n_points:
        cand = torch.as_tensor(rng.uniform([x0, y0], [x1, y1], size=(4096, 2)))
        d = box_distance(cand, walls).amin(-1)
        pts.append(cand[(d > 1e-3) & (d < 2 * r)])
    return torch.cat(pts)[:n_points]


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_wall_force_matches_numpy(name):
    scenario = get_scenario(name)
    rng = np.random.default_rng(0)
    pts = points_near_walls(scenario, 400, rng)  # [P, 2]
    walls = scenario.walls.double()
    r = scenario.agent_radius
    fx, fy = wall_contact_forces(pts[:, 0], pts[:, 1], walls, r, 1e2, 1e-3)
    ours = torch.stack((fx, fy), -1).numpy()
    ref = np_wall_force(pts.numpy(), walls.numpy(), r)
    assert np.abs(ref).max() > 1.0  # points this close to walls feel real forces
    np.testing.assert_allclose(ours, ref, rtol=1e-12, atol=1e-15)


def test_wall_force_hand_computed():
    """A centre at distance d from a face is pushed straight out by 100 k log(1 + e^{-(d - r)/k})."""
    boxes = torch.tensor([[0.0, -1.0, 1.0, 1.0]], dtype=torch.float64)
    r, k = 0.05, 1e-3
    def force(x, y):
        x, y = torch.tensor([x], dtype=torch.float64), torch.tensor([y], dtype=torch.float64)
        fx, fy = wall_contact_forces(x, y, boxes, r, 1e2, k)
        return fx.item(), fy.item()

    for d in (0.06, 0.05, 0.045, 0.0):  # outside the soft shell, touching, sunk 5e-3, on the face
        fx, fy = force(-d, 0.0)
        expected = -1e2 * k * np.logaddexp(0.0, -(d - r) / k) if d > 0 else 0.0
        assert fx == pytest.approx(expected, rel=1e-12, abs=1e-300)
        assert fy == 0.0
    # a diagonal corner: the push points from the corner to the centre
    d = np.hypot(0.03, 0.04)
    magnitude = 1e2 * k * np.logaddexp(0.0, -(d - r) / k)
    np.testing.assert_allclose(force(-0.03, 1.04), [-0.03 / d * magnitude, 0.04 / d * magnitude], rtol=1e-12)


class HeldActions:
    """Each agent holds a random direction for 10 to 40 steps, so it runs into walls and slides along them."""

    def __init__(self, seed, steps):
        self.rng, self.steps = np.random.default_rng(seed), steps
        self.current, self.left = None, None

    def __call__(self, t, pos):
        n = pos.shape[0]
        if self.current is None:
            self.current, self.left = self.rng.integers(1, 5, size=n), self.rng.integers(10, 40, size=n)
        renew = self.left <= 0
        self.current = np.where(renew, self.rng.integers(1, 5, size=n), self.current)
        self.left = np.where(renew, self.rng.integers(10, 40, size=n), self.left) - 1
        return self.current.copy()


@pytest.mark.parametrize("name", SCENARIO_NAMES)
@pytest.mark.parametrize("integrator", ["position_first", "velocity_first"])
def test_wall_trajectories_match_mpe_with_numpy_walls(name, integrator):
    """Our env against a second code path: mpe2's World, the numpy wall force, the numpy solid-wall rule."""
    scenario = get_scenario(name)
    n, r = scenario.n_agents, scenario.agent_radius
    env = make_env(scenario, num_envs=1, seed=0, dtype=torch.float64, integrator=integrator)
    start = env.reset().get(("agents", "position"))[0].numpy()  # a legal spawn
    inflated = scenario.solid_boxes.double().numpy() + np.array([-r, -r, r, r])
    world = mpe_world(n, r, order=integrator, walls=scenario.walls.double().numpy(), inflated=inflated)
    ref_p, ref_v, actions = mpe_run(world, start, np.zeros((n, 2)), HeldActions(1, 150))
    ours_p, ours_v = run_injected(env, start, np.zeros((n, 2)), actions)

    touching = box_distance(torch.as_tensor(ref_p), torch.as_tensor(inflated)).amin(-1) < 1e-9
    assert touching.float().mean() > 0.2, "the agents should spend much of the run pressed against walls"
    np.testing.assert_allclose(ours_p, ref_p, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours_v, ref_v, rtol=0, atol=1e-9)


def test_clamp_hand_computed():
    """A diagonal move into a wall: the centre stops one radius before the face, only v_x is zeroed."""
    scenario = Scenario(
        name="one_wall", bounds=(-2.0, -2.0, 2.0, 2.0), wall_boxes=((0.5, -1.0, 1.0, 1.0),), n_agents=2,
        agent_radius=0.05, max_steps=100,
        routes=(Route(spawn=((-1.5, -1.5, -1.0, -1.0),), goal=((-1.5, -1.5, -1.0, -1.0),)),),
    )
    env = make_env(scenario, num_envs=1, seed=0, dtype=torch.float64, integrator="position_first")
    # agent 0 at x = 0.25 (0.2 from the inflated face at 0.45) moving at (5, 1): it would reach x = 0.75
    pos0 = np.array([[0.25, 0.0], [-1.5, 1.5]])
    vel0 = np.array([[5.0, 1.0], [0.0, 0.0]])
    p, v = run_injected(env, pos0, vel0, np.zeros((1, 2), dtype=np.int64))
    np.testing.assert_allclose(p[0, 0], [0.45, 0.1], atol=1e-12)  # y moved with the old v_y (position first)
    np.testing.assert_allclose(v[0, 0], [0.0, 0.75], atol=1e-12)  # v_x stopped, v_y damped by 0.75


def driven_into_walls(env, steps, seed):
    """Step ``env``, each agent holding one direction for 5 to 60 steps; yields positions ``[B, n, 2]``."""
    gen = torch.Generator().manual_seed(seed)
    B, n = env.batch_size[0], env.scenario.n_agents
    action = torch.randint(1, 5, (B, n), generator=gen)
    left = torch.randint(5, 60, (B, n), generator=gen)
    td = env.reset()
    for _ in range(steps):
        renew = left <= 0
        action = torch.where(renew, torch.randint(1, 5, (B, n), generator=gen), action)
        left = torch.where(renew, torch.randint(5, 60, (B, n), generator=gen), left) - 1
        td.set(("agents", "action"), action)
        _, td = env.step_and_maybe_reset(td)
        yield td.get(("agents", "position"))


@pytest.mark.parametrize("name", SCENARIO_NAMES)
@pytest.mark.parametrize("sensitivity", [5.0, 50.0, 500.0])
def test_no_centre_ever_inside_a_wall(name, sensitivity):
    """>= 100k agent-steps per case, float32, at MPE's force and 10x / 100x it (0.2 to 20 units a step)."""
    B = 512
    env = make_env(name, num_envs=B, seed=int(sensitivity))
    env.world.constants = dataclasses.replace(env.world.constants, sensitivity=sensitivity)
    scenario = env.scenario
    n, r = scenario.n_agents, scenario.agent_radius
    walls = scenario.walls
    x0, y0, x1, y1 = scenario.bounds
    steps = -(-100_000 // (B * n)) + 10
    agent_steps, touching, longest_move, last = 0, 0, 0.0, None
    for pos in driven_into_walls(env, steps, seed=0):
        assert not inside_boxes(pos, walls).any(), "an agent centre is inside a wall"
        clearance = box_distance(pos.double(), walls.double()).amin(-1)  # [B, n]
        assert clearance.min() >= r - 1e-6, f"a disc overlaps a wall by {r - clearance.min().item():.2e}"
        assert pos[..., 0].min() >= x0 + r - 1e-6 and pos[..., 0].max() <= x1 - r + 1e-6
        assert pos[..., 1].min() >= y0 + r - 1e-6 and pos[..., 1].max() <= y1 - r + 1e-6
        agent_steps += B * n
        touching += int((clearance < r + 1e-4).sum())
        if last is not None:
            longest_move = max(longest_move, (pos - last).norm(dim=-1).max().item())
        last = pos
    assert agent_steps >= 100_000
    # the raised force is in effect: from rest, one step moves sensitivity * dt^2 (velocity first), at
    # MPE's force never more than 0.2 (terminal speed 2); the rooms are about 3 wide
    assert longest_move >= min(0.9 * sensitivity * 0.01, 1.0)
    assert touching / agent_steps > 0.1, "the agents should spend much of the run pressed against walls"
