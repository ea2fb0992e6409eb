"""Walls of any direction: the rasterisation of rotated segments (torchrl_damac.domain.rotated).

The oracle is a plain point test of the free space (inflated rotated rectangles written out here, not the
package's), sampled far finer than the grid.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage
from scipy.sparse import csgraph

from torchrl_damac.domain import LambdaField, Segment, WallMap, rasterise
from torchrl_damac.domain.fields import grid_graph
from torchrl_damac.domain.grid import ResolutionError

THETA = math.radians(30)
U, N = np.array([math.cos(THETA), math.sin(THETA)]), np.array([-math.sin(THETA), math.cos(THETA)])
CENTRE, HALF_WIDTH, THICKNESS, RADIUS = np.array([2.0, 1.5]), 0.2, 0.05, 0.1


def corridor_map(cell_size=0.1) -> WallMap:
    """A 4 x 3 room cut by a corridor at 30 degrees: two long walls 0.4 apart (0.2 of free width for the
    agents' centres), longer than the room, so the parts above and below never meet the corridor."""
    offset = HALF_WIDTH + THICKNESS / 2
    walls = [Segment(tuple(CENTRE + side * offset * N), 6.0, THETA, THICKNESS) for side in (-1, 1)]
    return WallMap((0.0, 0.0, 4.0, 3.0), segments=walls, agent_radius=RADIUS, cell_size=cell_size,
                   name="rotated_corridor")


def in_free(wm: WallMap, x, y) -> np.ndarray:
    """Points where an agent centre may be (the module docstring of walls.py), written out directly."""
    r = wm.agent_radius
    x0, y0, x1, y1 = wm.bounds
    x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
    ok = (x >= x0 + r) & (x <= x1 - r) & (y >= y0 + r) & (y <= y1 - r)
    for bx0, by0, bx1, by1 in wm.boxes:
        ok &= ~((x > bx0 - r) & (x < bx1 + r) & (y > by0 - r) & (y < by1 + r))
    for seg in wm.segments:
        dx, dy = x - seg.centre[0], y - seg.centre[1]
        along = dx * math.cos(seg.rotation) + dy * math.sin(seg.rotation)
        across = -dx * math.sin(seg.rotation) + dy * math.cos(seg.rotation)
        ok &= ~((np.abs(along) < seg.length / 2 + r) & (np.abs(across) < seg.thickness / 2 + r))
    return ok


def across(xy) -> np.ndarray:
    """Signed distance of points ``[..., 2]`` from the corridor's centre line."""
    return (np.asarray(xy) - CENTRE) @ N


@pytest.mark.parametrize("cell_size", (0.18, 0.1, 0.05))
def test_rotated_corridor_is_open_end_to_end_and_closed_across(cell_size):
    field = LambdaField(corridor_map(cell_size))
    grid, h = field.grid, cell_size
    start, goal = CENTRE - 1.6 * U, CENTRE + 1.6 * U
    path = field.path(start, goal)
    assert np.abs(across(path)).max() <= HALF_WIDTH + h * math.sqrt(2) / 2  # it follows the corridor
    rows, cols = grid.cell_of(path)
    lam = field.lambda_grid(goal)[rows, cols]
    assert lam[-1] == 1.0 and (np.diff(lam) > 0).all()  # 1 at the goal cell, decreasing away from it

    # every cell reachable from the corridor is in it: none lies beyond a wall
    reachable = np.isfinite(field.cost_grid(goal))
    r, c = np.nonzero(reachable)
    assert np.abs(across(grid.centre(r, c))).max() <= HALF_WIDTH + h * math.sqrt(2) / 2
    # and the room's parts above and below the walls are open among themselves
    above, below = CENTRE + 0.8 * N + 1.0 * U, CENTRE - 0.8 * N - 1.0 * U
    for point in (above, below):
        assert np.isfinite(field.cost_grid(point)[grid.cell_of(point + 0.3 * U)])
        assert not np.isfinite(field.cost_grid(point)[grid.cell_of(goal)])


@pytest.mark.parametrize("cell_size", (0.1, 0.05))
def test_blocked_cells_hold_no_free_space(cell_size):
    wm = corridor_map(cell_size)
    grid = rasterise(wm)
    ny, nx = grid.shape
    t = (np.arange(32) + 0.5) / 32
    xs = (np.arange(nx)[:, None] + t) * cell_size
    ys = (np.arange(ny)[:, None] + t) * cell_size
    sampled = in_free(wm, xs[None, :, None, :], ys[:, None, :, None]).any((-1, -2))  # [ny, nx]
    assert not (sampled & ~grid.free).any()
    assert (sampled == grid.free).mean() > 0.97  # the rest are slivers finer than the samples


def door_map(gap: float, cell_size=0.1) -> WallMap:
    """A 4 x 3 room split in two by a wall at 30 degrees through its centre, with a door ``gap`` wide."""
    half = (gap / 2 + 3.0 / 2)
    walls = [Segment(tuple(CENTRE + side * half * U), 3.0, THETA, THICKNESS) for side in (-1, 1)]
    return WallMap((0.0, 0.0, 4.0, 3.0), segments=walls, agent_radius=RADIUS, cell_size=cell_size)


@pytest.mark.parametrize("cell_size", (0.1, 0.05))
def test_a_door_an_agent_fits_through_stays_open(cell_size):
    one_side, other_side = CENTRE + 0.6 * N, CENTRE - 0.6 * N
    wide = LambdaField(door_map(2 * RADIUS + 0.04, cell_size))  # 0.04 of free width in the door
    assert np.isfinite(wide.cost_grid(one_side)[wide.grid.cell_of(other_side)])
    path = wide.path(one_side, other_side)
    assert np.linalg.norm(path - CENTRE, axis=1).min() < 0.2  # through the door
    shut = LambdaField(door_map(2 * RADIUS - 0.01, cell_size))  # a little narrower than an agent
    assert not np.isfinite(shut.cost_grid(one_side)[shut.grid.cell_of(other_side)])


def test_too_coarse_a_grid_for_a_segment_is_refused():
    wm = corridor_map()
    fit = (THICKNESS + 2 * RADIUS) / (math.cos(THETA) + math.sin(THETA))
    assert wm.max_cell_size() == pytest.approx(fit)
    with pytest.raises(ResolutionError, match=rf"segment 0 of map 'rotated_corridor'.*<= {fit:.6g}"):
        rasterise(wm, 0.2)


def test_a_quarter_turn_segment_is_its_box():
    quarter = float(np.float32(math.pi / 2))  # as VMAS stores it, 4e-8 off
    segment = WallMap((0.0, 0.0, 2.0, 2.0), segments=[Segment((1.0, 1.0), 1.0, quarter, 0.1)],
                      agent_radius=0.05, cell_size=0.1)
    box = WallMap((0.0, 0.0, 2.0, 2.0), boxes=[(0.95, 0.5, 1.05, 1.5)], agent_radius=0.05, cell_size=0.1)
    assert segment.wall_boxes == box.boxes and not segment.rotated_segments
    a, b = rasterise(segment), rasterise(box)
    assert all(np.array_equal(x, y) for x, y in ((a.free, b.free), (a.joined_x, b.joined_x),
                                                 (a.joined_y, b.joined_y)))


def random_map(rng) -> tuple[WallMap, float]:
    segments = [Segment(tuple(rng.uniform(0, 3, 2)), rng.uniform(1, 3), rng.uniform(0, math.pi),
                        rng.uniform(0, 0.05)) for _ in range(rng.integers(2, 6))]
    boxes = [tuple(np.concatenate([p, p + rng.uniform(0.1, 0.6, 2)])) for p in rng.uniform(0, 3, (2, 2))]
    wm = WallMap((0.0, 0.0, 3.0, 3.0), boxes=boxes, segments=segments, agent_radius=rng.uniform(0.03, 0.08),
                 cell_size=1.0)
    return wm, wm.max_cell_size() * rng.choice([1.0, 0.7])


@pytest.mark.parametrize("seed", range(6))
def test_random_rotated_walls_are_neither_crossed_nor_closed(seed):
    """The grid's connected parts against those of F sampled 24 times finer: no grid part spans two parts
    of F (a wall crossed), no large part of F falls into two grid parts (a passage closed)."""
    wm, h = random_map(np.random.default_rng(seed))
    grid = rasterise(wm, h)
    ny, nx = grid.shape
    k = 24
    centres = (np.arange(nx * k) + 0.5) * h / k, (np.arange(ny * k) + 0.5) * h / k
    fine, _ = ndimage.label(in_free(wm, centres[0][None, :], centres[1][:, None]), structure=np.ones((3, 3)))
    per_cell = fine.reshape(ny, k, nx, k).transpose(0, 2, 1, 3).reshape(ny * nx, k * k)
    dominant = np.full(ny * nx, -1)
    for cell in grid.free_cells:  # the part of F that fills most of the cell (cells mostly free only)
        labels = per_cell[cell][per_cell[cell] > 0]
        if labels.size >= k * k // 8:
            dominant[cell] = np.bincount(labels).argmax()
    _, part = csgraph.connected_components(grid_graph(grid), directed=False)
    cells = grid.free_cells[dominant[grid.free_cells] > 0]
    pairs = np.unique(np.stack([part[grid.free_index[cells]], dominant[cells]], 1), axis=0)
    assert len(np.unique(pairs[:, 0])) == len(pairs), "a grid part holds two parts of F: a wall was crossed"
    sizes = np.bincount(fine.ravel())
    big = [label for label in np.unique(pairs[:, 1]) if sizes[label] > 30 * k * k]
    for label in big:
        assert (pairs[:, 1] == label).sum() == 1, "a part of F fell into two grid parts: a passage was closed"
