"""Rasterising a :class:`~torchrl_damac.domain.walls.WallMap` with segments (walls of any direction).

The rule is grid.py's (:mod:`~torchrl_damac.domain.grid`), for inflated boxes and inflated rotated
rectangles together: a cell is **blocked** when the free space ``F`` meets it in zero area, two
side-by-side free cells are **joined** when ``F`` meets their common side in a segment of positive
length. Both tests stay exact, now on slanted edges too, up to rounding: a piece of ``F`` thinner than
:data:`SLIVER` (a millionth) of a cell side, from an inflated face that falls on a cell edge but is
computed a hair off it, is left out (grid.py's box code would keep it):

* Along a straight line every inflated wall, being convex and open, covers one open interval (a
  rotated rectangle's is the intersection of two slabs). Between consecutive interval ends and cell
  edges each piece of the line is wholly in or out of ``F``, so the pieces' midpoints decide whether
  ``F`` meets a side (or any stretch of the line) in positive length (:func:`free_along_verticals`).
* Cells: a vertical decomposition. The *events* are the abscissae of cell edges, wall corners, the
  shrunk bounds, and every crossing of a slanted wall edge with another wall edge or with a horizontal
  line (row edges, box edges, bounds). Between two consecutive events no edge ends or crosses another
  or a row edge, so ``F`` splits there into trapezoids that span the whole slab, each inside one row:
  ``F`` meets a cell in positive area exactly when, for one slab of the cell's column, the slab's
  middle vertical line meets ``F`` in positive length within the cell's row (:func:`rasterise_rotated`).

What keeps the grid sound. The two exact tests alone never close a passage an agent fits through (any
free path crosses only free, joined cells); the danger is the other way: one cell holding free space
on *both* sides of a wall joins them. Two guards:

* A rectangle can split a cell along its length only if it is thinner, inflated, than the cell is wide
  across it, ``h (|cos| + |sin|)``: :func:`~torchrl_damac.domain.grid.rasterise` refuses resolutions
  coarser than :meth:`WallMap.max_cell_size <torchrl_damac.domain.walls.WallMap.max_cell_size>` for
  maps with segments.
* Where a rotated wall's end or corner meets another wall or the bounds, a cell can still hold two
  pieces of ``F`` at any resolution (a wedge past the corner). Near rotated walls (the cells meeting an
  inflated rotated wall's bounding box, and their neighbours) each cell is therefore sampled on
  :data:`SPLIT_SAMPLES` ``x`` :data:`SPLIT_SAMPLES` points, its pieces are the 8-connected components of
  the free samples, and a join there is kept only if, at some sample position along the common side,
  the samples next to it on both sides belong to each cell's largest piece. Smaller pieces keep their
  cell's lambda but join nothing; a passage near a rotated wall narrower than about ``cell_size / 8``
  in free width (beyond the agent's diameter) can be closed there, so keep cells a few times finer
  than the narrowest door next to a rotated wall.

(Boxes are not checked, as for our scenarios, whose walls are at least a cell thick at their default
resolution; a map without segments is rasterised by grid.py's box code. Randomised maps of rotated walls
checked against a 24-fold finer sampling of ``F`` showed neither a wall crossed nor a passage closed:
``tests/domain/test_rotated.py``.)

Cost: ``O(S M K)`` for ``S`` slabs, ``M`` cuts per line and ``K`` walls, at construction only (in chunks
of :data:`CHUNK` elements): on a 120 x 120 grid, about 0.3 s for 10 rotated walls, 2 s for 50 and 10 s for
200 (one CPU core). Maps without rotated walls never come here.
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage

from .walls import WallMap

__all__ = ["free_along_verticals", "points_free", "rasterise_rotated"]

#: elements of the largest ``[lines, cuts, walls]`` comparison done at once
CHUNK = 4_000_000
#: sample points per cell side that tell a split cell's pieces apart
SPLIT_SAMPLES = 16
#: pieces of ``F`` thinner than this many cell sides are rounding error (an inflated face computed to
#: fall a hair off the cell edge it lies on, e.g. from float32 positions), not free space
SLIVER = 1e-6


def _walls(wall_map: WallMap) -> tuple[np.ndarray, np.ndarray]:
    """Inflated walls: boxes float64 ``[B, 4]`` ``(x0 - r, y0 - r, x1 + r, y1 + r)`` and rotated rectangles
    ``[K, 6]`` ``(cx, cy, cos, sin, half_length + r, half_thickness + r)``."""
    r = wall_map.agent_radius
    boxes = np.asarray(wall_map.wall_boxes, dtype=np.float64).reshape(-1, 4)
    boxes = np.concatenate([boxes[:, :2] - r, boxes[:, 2:] + r], axis=1)
    rects = [(*s.centre, np.cos(s.rotation), np.sin(s.rotation), s.length / 2 + r, s.thickness / 2 + r)
             for s in wall_map.rotated_segments]
    return boxes, np.array(rects, dtype=np.float64).reshape(-1, 6)


def _transposed(boxes: np.ndarray, rects: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The same walls with x and y exchanged (a reflection: a rectangle keeps its half sizes)."""
    return boxes[:, [1, 0, 3, 2]], rects[:, [1, 0, 3, 2, 4, 5]]


def _intervals(xs: np.ndarray, boxes: np.ndarray, rects: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The open intervals ``(lo, hi)`` ``[S, B + K]`` of y that each inflated wall covers on the vertical
    lines ``x = xs [S]`` (``(inf, -inf)`` where it misses the line)."""
    x = xs[:, None]
    inside = (x > boxes[:, 0]) & (x < boxes[:, 2])
    box_lo, box_hi = np.where(inside, boxes[:, 1], np.inf), np.where(inside, boxes[:, 3], -np.inf)
    cx, cy, c, s, a, b = rects.T
    dx = x - cx
    with np.errstate(divide="ignore", invalid="ignore"):
        # |dx c + dy s| < a (along the wall) and |dy c - dx s| < b (across it), dy = y - cy; c, s != 0
        p, q = (-a - dx * c) / s, (a - dx * c) / s
        u, v = (-b + dx * s) / c, (b + dx * s) / c
    lo = cy + np.maximum(np.minimum(p, q), np.minimum(u, v))
    hi = cy + np.minimum(np.maximum(p, q), np.maximum(u, v))
    hit = lo < hi
    rect_lo, rect_hi = np.where(hit, lo, np.inf), np.where(hit, hi, -np.inf)
    return np.concatenate([box_lo, rect_lo], axis=1), np.concatenate([box_hi, rect_hi], axis=1)


def free_along_verticals(xs, edges, x_range, y_range, boxes, rects) -> np.ndarray:
    """Whether ``F`` meets the vertical line ``x = xs[s]`` in positive length between ``edges[k]`` and
    ``edges[k + 1]``: bool ``[S, len(edges) - 1]``.

    Args:
        xs: abscissae ``[S]`` of the lines.
        edges: increasing ordinates ``[n + 1]`` (the rows' edges).
        x_range, y_range: the bounds shrunk by the agent radius (closed), ``(lo, hi)`` each.
        boxes, rects: the inflated walls (:func:`_walls`).
    """
    xs, edges = np.asarray(xs, dtype=np.float64), np.asarray(edges, dtype=np.float64)
    n, n_walls = len(edges) - 1, len(boxes) + len(rects)
    tol = SLIVER * (edges[1] - edges[0])
    out = np.zeros((len(xs), n), dtype=bool)
    cuts_per_line = 2 * n_walls + len(edges) + 2
    step = max(1, CHUNK // max(1, cuts_per_line * n_walls))
    for start in range(0, len(xs), step):  # chunks of lines, to bound memory; not a loop over envs
        x = xs[start:start + step]
        lo, hi = _intervals(x, boxes, rects)  # [S', W]
        fixed = np.concatenate([edges, np.clip(y_range, edges[0], edges[-1])])
        cuts = np.concatenate([np.clip(lo, edges[0], edges[-1]), np.clip(hi, edges[0], edges[-1]),
                               np.broadcast_to(fixed, (len(x), len(fixed)))], axis=1)
        cuts.sort(axis=1)
        mid = (cuts[:, 1:] + cuts[:, :-1]) / 2  # [S', M - 1]
        in_f = ((cuts[:, 1:] - cuts[:, :-1] > tol) & (mid >= y_range[0]) & (mid <= y_range[1])
                & ((x >= x_range[0]) & (x <= x_range[1]))[:, None])
        covered = ((lo[:, None, :] < mid[..., None]) & (mid[..., None] < hi[:, None, :])).any(-1)
        in_f &= ~covered
        row = np.clip(np.searchsorted(edges, mid) - 1, 0, n - 1)
        line = np.broadcast_to(np.arange(len(x))[:, None], mid.shape)
        np.logical_or.at(out[start:start + step], (line[in_f], row[in_f]), True)
    return out


def _edges_of(rects: np.ndarray) -> np.ndarray:
    """The four sides of each inflated rectangle, ``[4K, 2, 2]`` (start and end points)."""
    cx, cy, c, s, a, b = (col[:, None] for col in rects.T)
    su, sv = np.array([-1.0, 1.0, 1.0, -1.0]), np.array([-1.0, -1.0, 1.0, 1.0])
    corners = np.stack([cx + su * a * c - sv * b * s, cy + su * a * s + sv * b * c], axis=-1)  # [K, 4, 2]
    return np.stack([corners, np.roll(corners, -1, axis=1)], axis=2).reshape(-1, 2, 2)


def _events(edges_x, edges_y, x_range, y_range, boxes, rects) -> np.ndarray:
    """The abscissae between which the vertical decomposition is combinatorially constant (module
    docstring), sorted, unique, within the grid."""
    sides = _edges_of(rects)
    p, d = sides[:, 0], sides[:, 1] - sides[:, 0]  # [E, 2]
    horizontal = np.concatenate([edges_y, y_range, boxes[:, 1], boxes[:, 3]])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (horizontal[None, :] - p[:, 1:]) / d[:, 1:]  # [E, H]
        x_cross = p[:, :1] + t * d[:, :1]
        x_cross = x_cross[(t >= 0) & (t <= 1)]
        # slanted side i crossing side j: p_i + t d_i = p_j + u d_j
        w = p[None, :, :] - p[:, None, :]  # [E, E, 2], p_j - p_i
        den = d[:, None, 0] * d[None, :, 1] - d[:, None, 1] * d[None, :, 0]
        t2 = (w[..., 0] * d[None, :, 1] - w[..., 1] * d[None, :, 0]) / den
        u2 = (w[..., 0] * d[:, None, 1] - w[..., 1] * d[:, None, 0]) / den
        hit = (den != 0) & (t2 >= 0) & (t2 <= 1) & (u2 >= 0) & (u2 <= 1)
        x_pair = (p[:, None, 0] + t2 * d[:, None, 0])[hit]
    events = np.concatenate([edges_x, x_range, boxes[:, 0], boxes[:, 2], sides[:, 0, 0], x_cross, x_pair])
    events = events[np.isfinite(events)]
    return np.unique(events[(events >= edges_x[0]) & (events <= edges_x[-1])])


def rasterise_rotated(wall_map: WallMap, edges_x: np.ndarray, edges_y: np.ndarray):
    """grid.py's blocked/joined rule on a map with rotated walls (module docstring).

    Args:
        wall_map: the map (its boxes, axis-aligned and rotated segments all count).
        edges_x, edges_y: the cell edges ``[nx + 1]``, ``[ny + 1]`` (world units).

    Returns:
        ``(free [ny, nx], joined_x [ny, nx - 1], joined_y [ny - 1, nx])`` bool, as
        :class:`~torchrl_damac.domain.grid.OccupancyGrid` holds them.
    """
    r = wall_map.agent_radius
    x0, y0, x1, y1 = wall_map.bounds
    x_range, y_range = np.array([x0 + r, x1 - r]), np.array([y0 + r, y1 - r])
    boxes, rects = _walls(wall_map)
    events = _events(edges_x, edges_y, x_range, y_range, boxes, rects)
    wide = np.diff(events) > SLIVER * (edges_x[1] - edges_x[0])
    mids = ((events[1:] + events[:-1]) / 2)[wide]
    column = np.searchsorted(edges_x, mids) - 1
    free = np.zeros((len(edges_y) - 1, len(edges_x) - 1), dtype=bool)
    slab_free = free_along_verticals(mids, edges_y, x_range, y_range, boxes, rects)  # [S, ny]
    np.logical_or.at(free.T, column, slab_free)
    side_x = free_along_verticals(edges_x[1:-1], edges_y, x_range, y_range, boxes, rects).T  # [ny, nx - 1]
    joined_x = side_x & free[:, :-1] & free[:, 1:]
    t_boxes, t_rects = _transposed(boxes, rects)
    side_y = free_along_verticals(edges_y[1:-1], edges_x, y_range, x_range, t_boxes, t_rects)  # [ny - 1, nx]
    joined_y = side_y & free[:-1, :] & free[1:, :]
    _unjoin_split_cells(free, joined_x, joined_y, edges_x, edges_y, x_range, y_range, boxes, rects)
    return free, joined_x, joined_y


def points_free(x, y, x_range, y_range, boxes, rects) -> np.ndarray:
    """Whether points ``(x, y)`` (broadcast) are in ``F``: in the shrunk bounds (closed), strictly inside
    no inflated wall."""
    x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    ok = (x >= x_range[0]) & (x <= x_range[1]) & (y >= y_range[0]) & (y <= y_range[1])
    for bx0, by0, bx1, by1 in boxes:  # construction time, one pass per wall
        ok &= ~((x > bx0) & (x < bx1) & (y > by0) & (y < by1))
    for cx, cy, c, s, a, b in rects:
        dx, dy = x - cx, y - cy
        ok &= ~((np.abs(dx * c + dy * s) < a) & (np.abs(dy * c - dx * s) < b))
    return ok


def _unjoin_split_cells(free, joined_x, joined_y, edges_x, edges_y, x_range, y_range, boxes, rects,
                        samples: int = SPLIT_SAMPLES) -> None:
    """Where one cell holds free space on both sides of a rotated wall (near its ends), keep only the joins
    that the cell's largest piece makes with its neighbours' largest pieces (in place; module docstring).

    Pieces are the 8-connected components of ``samples x samples`` points per cell, sampled for the free
    cells that meet an inflated rotated wall's bounding box (nowhere else can a rotated wall split a cell)
    and their side neighbours. A join that involves a split cell is kept when, at some sample position
    along the common side, both cells' samples next to the side belong to their largest pieces.
    """
    ny, nx = free.shape
    h = edges_x[1] - edges_x[0]
    near = np.zeros_like(free)
    for cx, cy, c, s, a, b in rects:  # construction time, one pass per rotated wall
        ex, ey = abs(a * c) + abs(b * s), abs(a * s) + abs(b * c)  # half sizes of its bounding box
        c0, c1 = np.searchsorted(edges_x, [cx - ex, cx + ex]) - [1, 0]
        r0, r1 = np.searchsorted(edges_y, [cy - ey, cy + ey]) - [1, 0]
        near[max(r0, 0):r1 + 1, max(c0, 0):c1 + 1] = True
    near &= free
    sampled = ndimage.binary_dilation(near, structure=ndimage.generate_binary_structure(2, 1)) & free
    rows, cols = np.nonzero(sampled)
    if not near.any():
        return
    t = (np.arange(samples) + 0.5) / samples * h
    xs, ys = edges_x[cols][:, None] + t, edges_y[rows][:, None] + t  # [N, samples]
    inside = points_free(xs[:, None, :], ys[:, :, None], x_range, y_range, boxes, rects)  # [N, y, x]
    structure = np.zeros((3, 3, 3), dtype=bool)
    structure[1] = True  # 8-connected within a cell, never across cells
    label, _ = ndimage.label(inside, structure=structure)
    area = np.bincount(label.ravel())
    area[0] = 0
    flat = label.reshape(len(rows), -1)
    ordered = np.sort(flat, axis=1)
    pieces = (ordered[:, 0] > 0) + ((ordered[:, 1:] != ordered[:, :-1]) & (ordered[:, 1:] > 0)).sum(1)
    largest = flat[np.arange(len(rows)), np.argmax(area[flat], axis=1)]  # [N]
    split = pieces > 1
    main = np.where(split[:, None, None], label == largest[:, None, None], label > 0)  # [N, y, x]
    index = np.full((ny, nx), -1)
    index[rows, cols] = np.arange(len(rows))
    # sides x = edges_x[c + 1] between (r, c), (r, c + 1); then y = edges_y[r + 1] between (r, c), (r + 1, c)
    check_x = joined_x & (near[:, :-1] | near[:, 1:])
    r, c = np.nonzero(check_x)
    a, b = index[r, c], index[r, c + 1]
    joined_x[r, c] = (main[a, :, -1] & main[b, :, 0]).any(1)
    check_y = joined_y & (near[:-1, :] | near[1:, :])
    r, c = np.nonzero(check_y)
    a, b = index[r, c], index[r + 1, c]
    joined_y[r, c] = (main[a, -1, :] & main[b, 0, :]).any(1)
