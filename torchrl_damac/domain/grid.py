"""Rasterise a :class:`~torchrl_damac.envs.Scenario` into a coarse occupancy grid (Algorithm 2, line 1).

Grid conventions (used by every module of :mod:`torchrl_damac.domain`):

* Cell ``(row, col)`` covers ``[x0 + col h, x0 + (col + 1) h) x [y0 + row h, y0 + (row + 1) h)``,
  with ``(x0, y0)`` the lower-left corner of ``scenario.bounds`` and ``h`` the resolution (cell
  side, world units). Row 0 is the *bottom* of the world (plot with ``origin="lower"``).
* ``nx = ceil(width / h)``, ``ny = ceil(height / h)``; when ``h`` does not divide the map, the last
  column/row sticks out of the bounds (its outside part is simply not free space).
* Flat cell index ``row * nx + col``; *free index* = rank of a free cell among the free cells in
  that flat order (the node numbering of the shortest-path graph).

Free space ``F``: the points an agent's centre may occupy, i.e. inside the bounds shrunk by the
agent radius ``r`` and outside every wall box inflated by ``r`` (the physics keeps centres exactly
there). Walls are thereby inflated by the agent radius.

Blocked rule: a cell is **blocked** when the inflated walls (and the outside of the shrunk bounds)
cover it entirely, i.e. when ``F`` meets it in zero area; otherwise it is free. Two side-by-side
free cells are **joined** when ``F`` meets their common side in a segment of positive length (an
agent can cross from one to the other). Both tests are exact: all box edges and cell edges cut the
plane into elementary rectangles and segments that are each wholly inside or wholly outside ``F``,
so testing their midpoints decides (:func:`rasterise`).

Why this rule: the grid never invents a wall. Any passage an agent fits through stays open at every
resolution, so "unreachable goal" means the layout itself is closed. (A rule on cell *centres*
would close the Bottleneck's 0.25-wide opening at e.g. ``h = 0.125``, where both half-cells' centres
lie within ``r`` of a wall.) At the default resolution ``scenario.cell_size`` (the ASCII map's
cell: 0.25 for both paper maps, with ``agent_radius = 0.075``, so a cell is about 1.7 agent
diameters: the paper's coarse discretisation) the grid is the map itself: '#' cells are blocked,
every other cell is free, adjacent free cells are joined, and the Bottleneck's opening is one cell
wide.

Positions in a blocked cell (a centre resting exactly on an inflated wall's face, or points given
from outside ``F``) are mapped to the nearest free cell by Euclidean distance between cell centres
(:attr:`OccupancyGrid.nearest_free`, from :func:`scipy.ndimage.distance_transform_edt`), so every
position has a cell and lambda stays defined.

Any environment: :func:`rasterise` takes a :class:`~torchrl_damac.domain.walls.WallMap` (bounds, boxes,
segments of any direction, agent radius) as well as a scenario; a scenario is rasterised as its wall map
(:meth:`WallMap.from_scenario <torchrl_damac.domain.walls.WallMap.from_scenario>`), by the code above.
A map with segments (of any direction) gets the same rule computed by :mod:`~torchrl_damac.domain.rotated`,
which also handles slanted edges and leaves out pieces of free space thinner than a millionth of a cell
(rounding error where an inflated face falls on a cell edge), and a resolution no coarser than
:meth:`WallMap.max_cell_size <torchrl_damac.domain.walls.WallMap.max_cell_size>`; a map of boxes only
(every scenario) keeps the code above, bit for bit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import ndimage

from ..scenario import Box, Scenario
from .rotated import rasterise_rotated
from .walls import WallMap, as_wall_map

__all__ = ["OccupancyGrid", "ResolutionError", "rasterise"]


class ResolutionError(ValueError):
    """A grid resolution that cannot be used. The message names the argument ``resolution``; ``allowed``
    says what is allowed without naming it, for callers that name the setting their own way (the app's
    ``env.lambda_resolution``)."""

    def __init__(self, message: str, allowed: str):
        super().__init__(message)
        self.allowed = allowed


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """A rasterised scenario.

    Args:
        origin: world coordinates ``(x0, y0)`` of the lower-left corner of cell ``(0, 0)``.
        resolution: cell side ``h`` in world units.
        free: bool ``[ny, nx]``: the cell meets free space in positive area (row 0 at the bottom).
        joined_x: bool ``[ny, nx - 1]``: ``[r, c]`` when cells ``(r, c)`` and ``(r, c + 1)`` are both
            free and an agent can cross their common side.
        joined_y: bool ``[ny - 1, nx]``: the same for cells ``(r, c)`` and ``(r + 1, c)``.
    """

    origin: tuple[float, float]
    resolution: float
    free: np.ndarray
    joined_x: np.ndarray
    joined_y: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        """``(ny, nx)``: rows (along y) and columns (along x)."""
        return self.free.shape

    @cached_property
    def free_cells(self) -> np.ndarray:
        """Flat indices ``[n_free]`` of the free cells, increasing: free index -> flat index."""
        return np.flatnonzero(self.free.reshape(-1))

    @property
    def n_free(self) -> int:
        return int(self.free_cells.size)

    @cached_property
    def free_index(self) -> np.ndarray:
        """int64 ``[ny * nx]``: flat index -> free index, ``-1`` for a blocked cell."""
        index = np.full(self.free.size, -1, dtype=np.int64)
        index[self.free_cells] = np.arange(self.n_free)
        return index

    @cached_property
    def nearest_free(self) -> np.ndarray:
        """int64 ``[ny * nx]``: flat index -> free index of the nearest free cell (itself when free).

        Nearest by Euclidean distance between cell centres; ties broken by scipy's EDT.
        """
        _, (rows, cols) = ndimage.distance_transform_edt(~self.free, return_indices=True)
        return self.free_index[(rows * self.shape[1] + cols).reshape(-1)]

    def centre(self, row, col) -> np.ndarray:
        """World coordinates ``[..., 2]`` of the centres of cells ``(row, col)`` (arrays broadcast)."""
        h = self.resolution
        x = self.origin[0] + (np.asarray(col, dtype=np.float64) + 0.5) * h
        y = self.origin[1] + (np.asarray(row, dtype=np.float64) + 0.5) * h
        return np.stack(np.broadcast_arrays(x, y), -1)

    def cell_of(self, xy) -> tuple[np.ndarray, np.ndarray]:
        """``(row, col)`` int arrays ``[...]`` of the cells holding points ``xy [..., 2]`` (clamped to the
        grid)."""
        xy = np.asarray(xy, dtype=np.float64)
        ny, nx = self.shape
        col = np.clip(np.floor((xy[..., 0] - self.origin[0]) / self.resolution), 0, nx - 1).astype(np.int64)
        row = np.clip(np.floor((xy[..., 1] - self.origin[1]) / self.resolution), 0, ny - 1).astype(np.int64)
        return row, col

    def cells_meeting(self, box: Box) -> tuple[np.ndarray, np.ndarray]:
        """``(rows, cols)`` of the cells that meet ``box`` in positive area (any cell it touches if it is
        flat)."""
        ny, nx = self.shape
        (ox, oy), h = self.origin, self.resolution

        def span(lo, hi, o, n):
            first = int(np.clip(math.floor((lo - o) / h), 0, n - 1))
            last = int(np.clip(math.ceil((hi - o) / h) - 1, first, n - 1))
            return np.arange(first, last + 1)

        rows, cols = np.meshgrid(span(box[1], box[3], oy, ny), span(box[0], box[2], ox, nx), indexing="ij")
        return rows.reshape(-1), cols.reshape(-1)

    def describe_cell(self, row: int, col: int) -> str:
        """``"cell (row r, col c) centred at (x, y)"`` for error messages."""
        x, y = self.centre(row, col)
        return f"cell (row {int(row)}, col {int(col)}) centred at ({x:.3f}, {y:.3f})"


def _check_resolution(resolution, scenario: Scenario) -> float:
    if resolution is None:
        return float(scenario.cell_size)
    if isinstance(resolution, bool) or not isinstance(resolution, (int, float, np.floating, np.integer)):
        raise TypeError(f"resolution must be a number (cell side in world units) or None, got {resolution!r}")
    h = float(resolution)
    if not (math.isfinite(h) and h > 0):
        allowed = "must be a finite number > 0 (cell side in world units)"
        raise ResolutionError(f"resolution {allowed}, got {resolution!r}", allowed)
    return h


def free_space(scenario: Scenario | WallMap, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Whether points ``(x, y)`` (broadcast) may hold an agent centre: inside the bounds shrunk by the
    agent radius (closed) and not strictly inside any wall inflated by it (the axis-aligned walls,
    ``wall_boxes``, only)."""
    r = float(scenario.agent_radius)
    x0, y0, x1, y1 = scenario.bounds
    x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    ok = (x >= x0 + r) & (x <= x1 - r) & (y >= y0 + r) & (y <= y1 - r)
    for bx0, by0, bx1, by1 in scenario.wall_boxes:
        ok &= ~((x > bx0 - r) & (x < bx1 + r) & (y > by0 - r) & (y < by1 + r))
    return ok


def _check_segments_fit(wall_map: WallMap, h: float) -> None:
    """Refuse a cell side at which a segment could be split by one cell (:mod:`.rotated`)."""
    limits = wall_map.segment_cell_limits
    if not limits or h <= min(limits) * (1 + 1e-9):
        return
    k = int(np.argmin(limits))
    seg, r, fit = wall_map.segments[k], wall_map.agent_radius, limits[k]
    allowed = (f"must be <= {fit:.6g} for map {wall_map.name!r}: its segment {k} must be, inflated by the "
               "agent radius, at least as thick as a cell is wide across it")
    raise ResolutionError(
        f"resolution {h:g} is too coarse for segment {k} of map {wall_map.name!r} ({seg}): inflated by the "
        f"agent radius {r:g} it is {min(seg.length, seg.thickness) + 2 * r:.6g} thick, less than a cell is "
        f"wide across it ({h:g} x (|cos| + |sin|) of its rotation), so one cell could join the free space "
        f"on its two sides; use a resolution (cell_size) <= {fit:.6g}", allowed)


def rasterise(scenario: Scenario | WallMap, resolution: float | None = None) -> OccupancyGrid:
    """Discretise ``scenario`` into an occupancy grid of cell side ``resolution``.

    Args:
        scenario: the layout (bounds, walls, agent radius): a scenario or a
            :class:`~torchrl_damac.domain.walls.WallMap`.
        resolution: cell side in world units; ``None`` uses ``scenario.cell_size`` (the map's own cell).

    Returns:
        An :class:`OccupancyGrid` aligned to ``scenario.bounds``; rules in the module docstring.

    Raises:
        TypeError, ValueError: a resolution that is not a number, is ``<= 0``, or leaves fewer than
        2 cells along an axis (coarser than the map), or, for a map with segments, is coarser than
        ``WallMap.max_cell_size()``.
    """
    scenario = as_wall_map(scenario)
    h = _check_resolution(resolution, scenario)
    x0, y0, x1, y1 = scenario.bounds
    width, height = x1 - x0, y1 - y0
    # ceil with a tolerance so that h dividing the map exactly does not add a sliver cell
    nx, ny = (int(math.ceil(side / h - 1e-9)) for side in (width, height))
    if nx < 2 or ny < 2:
        allowed = (f"must be <= {min(width, height) / 2:g}: {h} is coarser than the map of scenario "
                   f"{scenario.name!r} ({width:g} x {height:g}), {nx} x {ny} cells, and a grid needs at "
                   "least 2 cells along each axis")
        raise ResolutionError(
            f"resolution {h} is coarser than the map of scenario {scenario.name!r} ({width:g} x {height:g}): "
            f"it gives {nx} x {ny} cells; a grid needs at least 2 cells along each axis, so the resolution "
            f"must be <= {min(width, height) / 2:g}", allowed
        )
    _check_segments_fit(scenario, h)
    r = float(scenario.agent_radius)
    walls = np.asarray(scenario.wall_boxes, dtype=np.float64).reshape(-1, 4)
    edges_x, edges_y = x0 + np.arange(nx + 1) * h, y0 + np.arange(ny + 1) * h
    # every abscissa where F or a cell can change: cell edges, inflated wall edges, shrunk bounds
    cuts_x = np.unique(np.concatenate([edges_x, walls[:, [0, 2]].ravel() + [-r, r] * len(walls),
                                       [x0 + r, x1 - r]]))
    cuts_y = np.unique(np.concatenate([edges_y, walls[:, [1, 3]].ravel() + [-r, r] * len(walls),
                                       [y0 + r, y1 - r]]))
    cuts_x = cuts_x[(cuts_x >= edges_x[0]) & (cuts_x <= edges_x[-1])]
    cuts_y = cuts_y[(cuts_y >= edges_y[0]) & (cuts_y <= edges_y[-1])]
    mid_x, mid_y = (cuts_x[1:] + cuts_x[:-1]) / 2, (cuts_y[1:] + cuts_y[:-1]) / 2
    col_of = np.searchsorted(edges_x, mid_x) - 1  # the cell column of each elementary interval
    row_of = np.searchsorted(edges_y, mid_y) - 1

    # cells: free when one of their elementary rectangles is in F
    in_f = free_space(scenario, mid_x[None, :], mid_y[:, None])  # [Ky, Kx]
    free = np.zeros((ny, nx), dtype=bool)
    np.logical_or.at(free, (row_of[:, None].repeat(len(mid_x), 1), col_of[None, :].repeat(len(mid_y), 0)),
                     in_f)
    # common vertical sides x = edges_x[c + 1] of cells (r, c), (r, c + 1): cut at the y cuts
    side_x = free_space(scenario, edges_x[None, 1:-1], mid_y[:, None])  # [Ky, nx - 1]
    joined_x = np.zeros((ny, nx - 1), dtype=bool)
    np.logical_or.at(joined_x, row_of, side_x)
    joined_x &= free[:, :-1] & free[:, 1:]
    side_y = free_space(scenario, mid_x[None, :], edges_y[1:-1, None])  # [ny - 1, Kx]
    joined_y = np.zeros((nx, ny - 1), dtype=bool)
    np.logical_or.at(joined_y, col_of, side_y.T)
    joined_y = joined_y.T & free[:-1, :] & free[1:, :]
    if scenario.segments:  # the same rule for walls of any direction, slivers of float error left out
        free, joined_x, joined_y = rasterise_rotated(scenario, edges_x, edges_y)
    if not free.any():
        raise ValueError(
            f"scenario {scenario.name!r} has no free space: walls inflated by the agent radius {r} "
            f"cover the map"
        )
    return OccupancyGrid(origin=(float(x0), float(y0)), resolution=h, free=free, joined_x=joined_x,
                         joined_y=joined_y)
