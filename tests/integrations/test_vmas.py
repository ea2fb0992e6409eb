"""Lambda for VMAS tasks (torchrl_damac.integrations.vmas), checked against VMAS's own geometry."""
from __future__ import annotations

import sys

import numpy as np
import pytest
import torch
from tensordict import TensorDict

pytest.importorskip("vmas")

from torchrl.envs.utils import check_env_specs  # noqa: E402

from torchrl_damac.domain import LambdaField, WallMapLambda  # noqa: E402
from torchrl_damac.integrations import vmas as adapter  # noqa: E402
from torchrl_damac.integrations.vmas import VmasLambda, make_vmas_env, vmas_wall_map  # noqa: E402

TASKS = ("give_way", "passage")


def direct_lambda(field: LambdaField, position, goal) -> float:
    """Lambda from the field's numpy tables: the goal's cell row, the position's cell (nearest free cell
    if blocked)."""
    nx = field.grid.shape[1]
    row, col = field.grid.cell_of(position)
    p = field.grid.nearest_free[row * nx + col]
    row, col = field.grid.cell_of(goal)
    g = field.grid.nearest_free[row * nx + col]
    return float(field.lambda_table[g, p])


def vmas_free(world, points: torch.Tensor, radius: float) -> torch.Tensor:
    """Where VMAS lets a disc of ``radius`` be: ``points [N, 2]`` within the semidims and clear of every
    colliding, unmovable landmark by VMAS's own distance and inside tests (one point per environment of
    ``world``, in chunks of its batch size; every environment holds the same walls)."""
    from vmas.simulator.core import Box
    from vmas.simulator.physics import _get_closest_point_box

    batch = world.batch_dim
    out = []
    for chunk in points.split(batch):
        n = len(chunk)
        chunk = torch.cat([chunk, chunk[:1].expand(batch - n, 2)])  # pad the last chunk
        ok = torch.ones(batch, dtype=torch.bool)
        for axis, semidim in enumerate((world.x_semidim, world.y_semidim)):
            if semidim is not None:
                ok &= chunk[:, axis].abs() <= semidim
        for landmark in world.landmarks:
            if not landmark.collide or landmark.movable:
                continue
            ok &= world.get_distance_from_point(landmark, chunk) >= radius  # beyond VMAS's contact margin
            if isinstance(landmark.shape, Box):  # is_overlapping's test of a point inside a box
                pos = landmark.state.pos
                closest = _get_closest_point_box(pos, landmark.state.rot, landmark.shape.width,
                                                 landmark.shape.length, chunk)
                ok &= ~(torch.linalg.vector_norm(chunk - pos, dim=-1)
                        < torch.linalg.vector_norm(closest - pos, dim=-1))
        out.append(ok[:n])
    return torch.cat(out)


@pytest.fixture(scope="module", params=TASKS)
def big_env(request):
    """2048 identical environments after a full reset: env 0 is the one under test, the others hold the
    sample points for VMAS's distance functions (one point per environment)."""
    return make_vmas_env(request.param, num_envs=2048, seed=0, lambda_kwargs={"cell_size": 0.08})


def test_lambda_is_one_at_the_goal_and_rises_along_the_path(big_env):
    big_env.reset()
    lam = big_env.transform
    field = lam.fields[int(lam.env_layout[0])]
    position, goal = (t[0].numpy() for t in lam.read_positions(None))
    for i in range(len(position)):
        assert direct_lambda(field, goal[i], goal[i]) == 1.0
        path = field.path(position[i], goal[i])
        values = np.array([direct_lambda(field, p, goal[i]) for p in path])
        assert values[-1] == 1.0 and (np.diff(values) > 0).all()


def test_no_cell_inside_a_wall_is_reachable(big_env):
    big_env.reset()
    lam = big_env.transform
    world = lam.world()
    field = lam.fields[int(lam.env_layout[0])]
    grid, h = field.grid, field.grid.resolution
    _, goal = lam.read_positions(None)
    reachable = np.isfinite(field.cost_grid(goal[0, 0].numpy()))
    rows, cols = np.nonzero(reachable)
    k = 12  # samples per cell side
    t = (np.arange(k) + 0.5) / k
    xs = grid.origin[0] + (cols[:, None, None] + t[None, None, :]) * h
    ys = grid.origin[1] + (rows[:, None, None] + t[None, :, None]) * h
    points = torch.tensor(np.stack(np.broadcast_arrays(xs, ys), -1).reshape(-1, 2), dtype=torch.float32)
    free = vmas_free(world, points, field.scenario.agent_radius)
    per_cell = free.reshape(len(rows), k * k).any(1).numpy()
    assert per_cell.all(), [grid.describe_cell(r, c) for r, c in zip(rows[~per_cell], cols[~per_cell])]
    centres = grid.centre(rows, cols)
    if lam.scenario_name == "give_way":  # the corridor and the niche only: nothing above the ceilings
        assert ((np.abs(centres[:, 0]) <= 0.2 + h) | (centres[:, 1] <= 0.2)).all()
    else:  # passage: both sides of the wall, joined through the gap only
        assert (centres[:, 1] > 0.2).any() and (centres[:, 1] < -0.2).any()


@pytest.mark.parametrize("task", TASKS)
def test_lambda_is_batched_and_matches_a_direct_lookup(task):
    env = make_vmas_env(task, num_envs=6, seed=1)
    check_env_specs(env)
    td = env.rollout(8, break_when_any_done=False)
    lam = env.transform
    assert td["agents", "lambda"].shape == td["agents", "observation"].shape[:-1] + (1,)
    observation = td["next", "agents", "observation"]
    position = observation[..., :2]
    if task == "give_way":  # goals stand still: the simulator's
        goal = lam.read_positions(None)[1][:, None].expand_as(position)
    else:  # passage observes goal - position
        goal = observation[..., 4:6] + position
    got = td["next", "agents", "lambda"].squeeze(-1)
    for e, t, i in np.ndindex(*got.shape):
        field = lam.fields[int(lam.env_layout[e])]
        assert got[e, t, i].item() == pytest.approx(direct_lambda(field, position[e, t, i].numpy(),
                                                                  goal[e, t, i].numpy()), abs=1e-6)


def test_walls_that_move_at_reset_get_their_own_tables():
    env = make_vmas_env("passage", num_envs=6, seed=0)
    env.reset()
    assert (env.transform.env_layout == env.transform.env_layout[0]).all()  # a full reset: one gap for all
    for _ in range(3):  # partial resets draw each environment's gap anew
        env.reset(TensorDict({"_reset": torch.tensor([True, False, True, False, True, False])[:, None]},
                             batch_size=[6]))
    lam = env.transform
    assert lam.n_layouts > 1
    position, goal = lam.read_positions(None)
    got = lam.lookup(position, goal, lam.env_layout)
    for e in range(6):
        alone = WallMapLambda(vmas_wall_map(env, env_index=e, cell_size=lam.field.grid.resolution))
        assert torch.equal(got[e], alone.lookup(position[e:e + 1], goal[e:e + 1])[0])


def test_the_wall_map_of_give_way():
    env = make_vmas_env("give_way", num_envs=1)
    wm = vmas_wall_map(env)
    margin = adapter._vmas()[1]
    assert wm.name == "give_way" and wm.agent_radius == pytest.approx(0.16)
    assert len(wm.segments) == 8 and not wm.rotated_segments  # lines at 0 and 90 degrees
    assert wm.bounds == pytest.approx((-2.5 - margin, -0.2 - margin, 2.5 + margin, 0.68 + margin), abs=1e-6)
    assert wm.cell_size == pytest.approx(0.32)  # one agent diameter


def test_errors():
    with pytest.raises(ValueError, match=r"unknown VMAS scenario 'give_wy'; VMAS's scenarios .*'give_way'"):
        make_vmas_env("give_wy")
    with pytest.raises(ValueError, match=r"agent\(s\) \['agent_0'.*have no 'goal' attribute"):
        make_vmas_env("joint_passage")
    with pytest.raises(ValueError, match=r"goal .* of agent 0 .* lies inside a wall of map 'give_way'"):
        make_vmas_env("give_way", lambda_kwargs={"agent_radius": 0.21}).reset()  # the corridor closes
    env = make_vmas_env("give_way", num_envs=2)
    with pytest.raises(RuntimeError, match="reads VMAS's simulator"):
        env.transform(env.reset())
    with pytest.raises(ValueError, match=r"unknown agent group 'robots'.*\['agents'\]"):
        VmasLambda(env.base_env, group="robots")


def test_a_missing_vmas_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "vmas", None)
    monkeypatch.setitem(sys.modules, "vmas.simulator", None)
    with pytest.raises(ImportError, match=r'pip install "torchrl_damac\[vmas\]"'):
        adapter._vmas()


def test_pictures_take_the_scenarios_own_options(tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pictured = []

    def record(env, path):  # VMAS's render is slow: the test checks which env would be drawn, and where
        pictured.append((vmas_wall_map(env), path))
        return plt.figure()

    monkeypatch.setattr(adapter, "vmas_lambda_figure", record)
    written = adapter.write_vmas_lambda_figures(tmp_path, ["passage"], scenario_kwargs={"n_passages": 4})
    assert written == [tmp_path / "vmas_lambda_passage_n_passages4.png"] == [pictured[0][1]]
    one_gap = vmas_wall_map(make_vmas_env("passage", num_envs=1, seed=0))
    assert len(pictured[0][0].boxes) == len(one_gap.boxes) - 3  # 4 blocks of the wall removed, not 1


def test_scenario_options_from_the_command_line():
    assert adapter._scenario_option("n_passages=4") == ("n_passages", 4)
    assert adapter._scenario_option("shared_reward=True") == ("shared_reward", True)
    assert adapter._scenario_option("mode=fast") == ("mode", "fast")
    with pytest.raises(ValueError, match=r"KEY=VALUE .* got 'n_passages'"):
        adapter._scenario_option("n_passages")
