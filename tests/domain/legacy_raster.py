"""The box rasteriser of :mod:`torchrl_damac.domain.grid` as it was before wall maps, frozen
here as the reference for ``test_wallmap_equivalence.py``: our scenarios must keep their lambda values
bit for bit now that they go through :class:`~torchrl_damac.domain.walls.WallMap`.

Only the rasterisation is frozen (the solver and the normalisation did not change); the code is that of
``rasterise`` / ``free_space`` then, with the resolution checks left out.
"""
from __future__ import annotations

import math

import numpy as np


def legacy_free_space(scenario, x, y):
    r = float(scenario.agent_radius)
    x0, y0, x1, y1 = scenario.bounds
    x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    ok = (x >= x0 + r) & (x <= x1 - r) & (y >= y0 + r) & (y <= y1 - r)
    for bx0, by0, bx1, by1 in scenario.wall_boxes:
        ok &= ~((x > bx0 - r) & (x < bx1 + r) & (y > by0 - r) & (y < by1 + r))
    return ok


def legacy_rasterise(scenario, h: float):
    """``(free, joined_x, joined_y)`` of ``scenario`` at cell side ``h``, as the old ``rasterise`` gave."""
    x0, y0, x1, y1 = scenario.bounds
    width, height = x1 - x0, y1 - y0
    nx, ny = (int(math.ceil(side / h - 1e-9)) for side in (width, height))
    r = float(scenario.agent_radius)
    walls = np.asarray(scenario.wall_boxes, dtype=np.float64).reshape(-1, 4)
    edges_x, edges_y = x0 + np.arange(nx + 1) * h, y0 + np.arange(ny + 1) * h
    cuts_x = np.unique(np.concatenate([edges_x, walls[:, [0, 2]].ravel() + [-r, r] * len(walls),
                                       [x0 + r, x1 - r]]))
    cuts_y = np.unique(np.concatenate([edges_y, walls[:, [1, 3]].ravel() + [-r, r] * len(walls),
                                       [y0 + r, y1 - r]]))
    cuts_x = cuts_x[(cuts_x >= edges_x[0]) & (cuts_x <= edges_x[-1])]
    cuts_y = cuts_y[(cuts_y >= edges_y[0]) & (cuts_y <= edges_y[-1])]
    mid_x, mid_y = (cuts_x[1:] + cuts_x[:-1]) / 2, (cuts_y[1:] + cuts_y[:-1]) / 2
    col_of = np.searchsorted(edges_x, mid_x) - 1
    row_of = np.searchsorted(edges_y, mid_y) - 1
    in_f = legacy_free_space(scenario, mid_x[None, :], mid_y[:, None])
    free = np.zeros((ny, nx), dtype=bool)
    np.logical_or.at(free, (row_of[:, None].repeat(len(mid_x), 1), col_of[None, :].repeat(len(mid_y), 0)),
                     in_f)
    side_x = legacy_free_space(scenario, edges_x[None, 1:-1], mid_y[:, None])
    joined_x = np.zeros((ny, nx - 1), dtype=bool)
    np.logical_or.at(joined_x, row_of, side_x)
    joined_x &= free[:, :-1] & free[:, 1:]
    side_y = legacy_free_space(scenario, mid_x[None, :], edges_y[1:-1, None])
    joined_y = np.zeros((nx, ny - 1), dtype=bool)
    np.logical_or.at(joined_y, col_of, side_y.T)
    joined_y = joined_y.T & free[:-1, :] & free[1:, :]
    return free, joined_x, joined_y
