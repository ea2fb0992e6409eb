"""Agent-agent physics against mpe2's ``World.step`` (float64), in both integrator orders.

mpe2 integrates position first; for the original MPE order (velocity first) the oracle is mpe2's
world with its ``integrate_state`` rewritten in that order (``envs_oracles._OracleWorld``). The room
is large, its only wall is far away in a corner, and the agents stay far from its bounds, so only
agent contacts and actions act.
"""
import numpy as np
import pytest
import torch
from envs_helpers import run_injected
from envs_oracles import mpe_run, mpe_world

from torchrl_damac import Scenario, make_env
from torchrl_damac.envs import Route

N_AGENTS, RADIUS, STEPS = 6, 0.05, 200


def open_room(n_agents=N_AGENTS, radius=RADIUS):
    """A 40 x 40 room; one small wall in a far corner (its force on agents near the origin is < 1e-18)."""
    return Scenario(
        name="open_room", bounds=(-20.0, -20.0, 20.0, 20.0), wall_boxes=((19.0, 19.0, 19.5, 19.5),),
        n_agents=n_agents, agent_radius=radius, max_steps=10_000,
        routes=(Route(spawn=((-1.0, -1.0, 1.0, 1.0),), goal=((-1.0, -1.0, 1.0, 1.0),)),),
    )


class Policy:
    """Random actions; with probability ``bias`` an agent instead pushes toward the origin along its
    larger coordinate, so the discs keep running into each other. ``steps`` actions are drawn."""

    def __init__(self, seed, steps, bias):
        self.rng = np.random.default_rng(seed)
        self.steps, self.bias = steps, bias

    def __call__(self, t, pos):
        n = pos.shape[0]
        along_x = np.abs(pos[:, 0]) >= np.abs(pos[:, 1])
        toward = np.where(along_x, np.where(pos[:, 0] > 0, 1, 2), np.where(pos[:, 1] > 0, 3, 4))
        return np.where(self.rng.random(n) < self.bias, toward, self.rng.integers(0, 5, size=n))


def overlapping_pair_steps(pos):
    """Number of (step, pair) with the two discs overlapping (``pos [T, n, 2]``)."""
    d = np.linalg.norm(pos[:, :, None] - pos[:, None], axis=-1)
    return int(((d < 2 * RADIUS).sum() - pos.shape[0] * pos.shape[1]) // 2)


def compare(integrator, max_speed, seed, half, bias, steps):
    """Run mpe2 (the oracle) and our env from the same state with the same actions; returns both runs."""
    rng = np.random.default_rng(seed)
    pos0 = rng.uniform(-half, half, size=(N_AGENTS, 2))
    vel0 = rng.uniform(-0.5, 0.5, size=(N_AGENTS, 2))
    world = mpe_world(N_AGENTS, RADIUS, order=integrator, max_speed=max_speed)
    ref_p, ref_v, actions = mpe_run(world, pos0, vel0, Policy(seed, steps, bias))
    env = make_env(open_room(), num_envs=1, seed=0, dtype=torch.float64, integrator=integrator,
                   max_speed=max_speed, n_rays=0, sensor_resolution=0.5)
    ours_p, ours_v = run_injected(env, pos0, vel0, actions)
    assert np.abs(ref_p).max() < 15, "agents drifted to the room's bounds"
    return (ours_p, ours_v), (ref_p, ref_v)


# Contacts at MPE's constants are chaotic: a 1-ulp change of one coordinate grows ~10x every few steps
# while discs press into each other (see test_mpe_contacts_are_chaotic), so two correct float64
# implementations that round differently (here: the order of the force sums) agree to 1e-9 over 200
# steps only on trajectories with moderate contacts. The 200-step check uses such a trajectory
# (seed 3: 11 to 35 overlapping pair-steps, error <= 2e-12 in all four variants); the heavy-contact
# check (25 to 49 overlapping pair-steps in 20 steps, error <= 2e-12) is held to 1e-9 over 20 steps.
@pytest.mark.parametrize("integrator", ["position_first", "velocity_first"])
@pytest.mark.parametrize("max_speed", [None, 0.7])
def test_agent_contacts_match_mpe_200_steps(integrator, max_speed):
    (ours_p, ours_v), (ref_p, ref_v) = compare(integrator, max_speed, seed=3, half=0.3, bias=0.1, steps=STEPS)
    assert overlapping_pair_steps(ref_p) >= 10
    np.testing.assert_allclose(ours_p, ref_p, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours_v, ref_v, rtol=0, atol=1e-9)


@pytest.mark.parametrize("integrator", ["position_first", "velocity_first"])
def test_heavy_contacts_match_mpe_20_steps(integrator):
    (ours_p, ours_v), (ref_p, ref_v) = compare(integrator, None, seed=0, half=0.15, bias=0.7, steps=20)
    assert overlapping_pair_steps(ref_p) >= 20
    np.testing.assert_allclose(ours_p, ref_p, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours_v, ref_v, rtol=0, atol=1e-9)


def test_mpe_contacts_are_chaotic():
    """Why the horizons above: mpe2 against itself, one coordinate moved by one ulp, heavy contacts."""
    rng = np.random.default_rng(0)
    pos0 = rng.uniform(-0.15, 0.15, size=(N_AGENTS, 2))
    vel0 = rng.uniform(-0.5, 0.5, size=(N_AGENTS, 2))
    ref_p, _, actions = mpe_run(mpe_world(N_AGENTS, RADIUS), pos0, vel0, Policy(0, STEPS, 0.7))
    nudged = pos0.copy()
    nudged[0, 0] = np.nextafter(nudged[0, 0], 1.0)
    twin_p, _, _ = mpe_run(mpe_world(N_AGENTS, RADIUS), nudged, vel0, actions)
    assert np.abs(twin_p - ref_p).max() > 1e-6


def test_integrator_orders_differ():
    """The two orders are genuinely different dynamics (guards against an option that is ignored)."""
    rng = np.random.default_rng(1)
    pos0 = rng.uniform(-0.15, 0.15, size=(N_AGENTS, 2))
    vel0 = rng.uniform(-0.5, 0.5, size=(N_AGENTS, 2))
    actions = mpe_run(mpe_world(N_AGENTS, RADIUS), pos0, vel0, Policy(1, 20, 0.7))[2]
    runs = [
        run_injected(make_env(open_room(), num_envs=1, seed=0, dtype=torch.float64, integrator=o, n_rays=0,
                              sensor_resolution=0.5), pos0, vel0, actions)[0]
        for o in ("position_first", "velocity_first")
    ]
    assert np.abs(runs[0] - runs[1]).max() > 1e-3


def test_free_flight_hand_computed():
    """Action +x held from rest, no contact (two agents 4 apart): closed forms of both integrators.

    dt 0.1, damping 0.25, force 5, mass 1: ``v_k = 0.75 v_{k-1} + 0.5`` = 0.5, 0.875, 1.15625.
    """
    pos0 = np.array([[0.0, 0.0], [0.0, 4.0]])
    for integrator in ("position_first", "velocity_first"):
        env = make_env(open_room(n_agents=2), num_envs=1, seed=0, dtype=torch.float64, integrator=integrator,
                       n_rays=0, sensor_resolution=0.5)
        p, v = run_injected(env, pos0, np.zeros((2, 2)), np.array([[2, 0]] * 3))
        np.testing.assert_allclose(v[:, 0, 0], [0.5, 0.875, 1.15625], atol=1e-12)
        # position first moves with the old velocity, velocity first with the new one
        expected = [0.0, 0.05, 0.1375] if integrator == "position_first" else [0.05, 0.1375, 0.253125]
        np.testing.assert_allclose(p[:, 0, 0], expected, atol=1e-12)
        np.testing.assert_allclose(p[:, 0, 1], 0.0, atol=1e-15)
        np.testing.assert_allclose(p[:, 1], np.tile([0.0, 4.0], (3, 1)), atol=1e-15)  # the no-op agent stays
