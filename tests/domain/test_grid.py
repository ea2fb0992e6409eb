"""Rasterising scenarios: the paper maps at their own resolution, the blocked rule at finer ones,
bad resolutions."""
import math

import numpy as np
import pytest
from lambda_oracles import RADIUS, H, ascii_rows

from torchrl_damac import get_scenario
from torchrl_damac.domain import rasterise


@pytest.mark.parametrize("name", ["bottleneck", "crossing_corridor"])
def test_default_grid_is_the_ascii_map(name):
    rows = ascii_rows(name)
    grid = rasterise(get_scenario(name))
    assert grid.resolution == 0.25
    expected = np.array([[ch != "#" for ch in row] for row in rows])[::-1]  # grid row 0 is the bottom
    np.testing.assert_array_equal(grid.free, expected)
    # at the map's own cell, any two side-by-side free cells are joined
    np.testing.assert_array_equal(grid.joined_x, expected[:, :-1] & expected[:, 1:])
    np.testing.assert_array_equal(grid.joined_y, expected[:-1, :] & expected[1:, :])


def test_bottleneck_opening_is_one_cell_wide():
    grid = rasterise(get_scenario("bottleneck"))
    # ASCII rows 6 and 7 (from the top) are the wall with the opening: grid rows 6 and 5 of 13
    for row in (5, 6):
        assert np.flatnonzero(grid.free[row]).tolist() == [6]


def sampled_free_space(rows, x, y):
    """Oracle for F from the ASCII characters: inside the bounds shrunk by r, not strictly inside a '#' cell
    inflated by r."""
    n_rows, n_cols = len(rows), len(rows[0])
    x0, y0 = -n_cols * H / 2, -n_rows * H / 2
    ok = (x >= x0 + RADIUS) & (x <= -x0 - RADIUS) & (y >= y0 + RADIUS) & (y <= -y0 - RADIUS)
    for r, row in enumerate(rows):
        for c, ch in enumerate(row):
            if ch == "#":
                wx, wy = x0 + c * H, y0 + (n_rows - 1 - r) * H
                ok &= ~((x > wx - RADIUS) & (x < wx + H + RADIUS) & (y > wy - RADIUS) & (y < wy + H + RADIUS))
    return ok


@pytest.mark.parametrize("name", ["bottleneck", "crossing_corridor"])
@pytest.mark.parametrize("h", [0.125, 0.1, 0.3, 0.55])
def test_blocked_and_joined_rules_by_sampling(name, h):
    """A cell is free iff some of it is free space; two cells are joined iff some of their common side is."""
    rows, scenario = ascii_rows(name), get_scenario(name)
    grid = rasterise(scenario, resolution=h)
    ny, nx = grid.shape
    x0, y0 = scenario.bounds[:2]
    k = (np.arange(N_SAMPLES) + 0.5) / N_SAMPLES  # sample fractions inside a cell / along a side
    xs = x0 + (np.arange(nx)[:, None] + k) * h  # [nx, N]
    ys = y0 + (np.arange(ny)[:, None] + k) * h  # [ny, N]
    inside = sampled_free_space(rows, xs[None, :, None, :], ys[:, None, :, None])  # [ny, nx, N, N]
    free = inside.any((2, 3))
    np.testing.assert_array_equal(grid.free, free)
    side_x = sampled_free_space(rows, x0 + np.arange(1, nx)[None, :, None] * h, ys[:, None, :]).any(-1)
    np.testing.assert_array_equal(grid.joined_x, side_x & free[:, :-1] & free[:, 1:])
    side_y = sampled_free_space(rows, xs[None, :, :], y0 + np.arange(1, ny)[:, None, None] * h).any(-1)
    np.testing.assert_array_equal(grid.joined_y, side_y & free[:-1, :] & free[1:, :])


N_SAMPLES = 40


def test_nearest_free_is_a_closest_free_cell():
    grid = rasterise(get_scenario("bottleneck"), resolution=0.125)
    ny, nx = grid.shape
    free = np.argwhere(grid.free)
    for flat in range(ny * nx):
        r, c = divmod(flat, nx)
        chosen = grid.free_cells[grid.nearest_free[flat]]
        cr, cc = divmod(int(chosen), nx)
        best = ((free - (r, c)) ** 2).sum(1).min()
        assert (cr - r) ** 2 + (cc - c) ** 2 == best
        assert grid.free[cr, cc]


def test_resolution_that_does_not_divide_the_map():
    grid = rasterise(get_scenario("bottleneck"), resolution=0.3)  # 3.25 / 0.3 = 10.8 -> 11 cells
    assert grid.shape == (11, 11)
    # the last column [-1.625 + 3.0, -1.625 + 3.3] lies beyond the walls and the bounds
    assert not grid.free[:, -1].any()
    assert math.isclose(grid.centre(0, 10)[0], -1.625 + 10.5 * 0.3)


@pytest.mark.parametrize("bad", [0, 0.0, -0.25, float("nan"), float("inf")])
def test_resolution_must_be_positive_and_finite(bad):
    with pytest.raises(ValueError, match="resolution must be a finite number > 0"):
        rasterise(get_scenario("bottleneck"), resolution=bad)


@pytest.mark.parametrize("bad", ["0.25", True, [0.25]])
def test_resolution_must_be_a_number(bad):
    with pytest.raises(TypeError, match="resolution must be a number"):
        rasterise(get_scenario("bottleneck"), resolution=bad)


def test_resolution_coarser_than_the_map():
    with pytest.raises(ValueError, match=r"coarser than the map.*1 x 1 cells.*must be <= 1.625"):
        rasterise(get_scenario("bottleneck"), resolution=4.0)
