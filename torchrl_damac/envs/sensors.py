"""Wall sensors: range readings along fixed directions, exact or from a precomputed table.

Casting rays against every wall box at every step costs ``[*B, n, K, W]`` work; the walls never move,
so :class:`RangeTable` casts them once per scenario from the centre of every cell of a fine raster
and a step only gathers one row per agent (nearest raster cell). The table's error is bounded by the
raster: a reading differs from the exact one at the agent's position by at most about
``resolution / sqrt(2)`` away from box corners, where range jumps.
"""
from __future__ import annotations

import math

import torch

__all__ = ["ray_directions", "ray_distances", "RangeTable"]


def ray_directions(n_rays: int, dtype=torch.float32) -> torch.Tensor:
    """``[K, 2]`` unit vectors at angles ``2 pi k / K``, starting along +x, counter-clockwise."""
    angles = torch.arange(n_rays, dtype=torch.float64) * (2 * math.pi / max(n_rays, 1))
    dirs = torch.stack((angles.cos(), angles.sin()), -1)
    dirs[dirs.abs() < 1e-12] = 0.0
    return dirs.to(dtype)


def ray_distances(
    points: torch.Tensor, boxes: torch.Tensor, directions: torch.Tensor, max_range: float, chunk: int = 4096
) -> torch.Tensor:
    """Exact distance from each point along each direction to the first box (slab method).

    Args:
        points: ``[P, 2]`` ray origins.
        boxes: ``[W, 4]`` ``(x_min, y_min, x_max, y_max)``.
        directions: ``[K, 2]`` unit vectors.
        max_range: readings are capped at this value.

    Returns:
        ``[P, K]`` in ``[0, max_range]``; 0 for a point inside a box.
    """
    out = []
    lo, hi = boxes[:, :2], boxes[:, 2:]  # [W, 2]
    d = directions.unsqueeze(-2)  # [K, 1, 2]
    tiny = torch.finfo(points.dtype).tiny
    inv = torch.where(d == 0, torch.full_like(d, float("inf")), 1.0 / torch.where(d == 0, tiny, d))
    for start in range(0, points.shape[0], chunk):
        p = points[start:start + chunk, None, None, :]  # [P, 1, 1, 2]
        # along an axis the ray does not move on, the slab is [-inf, inf] inside it, empty outside
        t1 = (lo - p) * inv
        t2 = (hi - p) * inv
        parallel = d == 0
        inside_slab = (p > lo) & (p < hi)
        t_min = torch.where(parallel, torch.where(inside_slab, -float("inf"), float("inf")),
                            torch.minimum(t1, t2))
        t_max = torch.where(parallel, torch.where(inside_slab, float("inf"), -float("inf")),
                            torch.maximum(t1, t2))
        t_near = t_min.amax(-1)  # [P, K, W]
        t_far = t_max.amin(-1)
        hit = (t_near <= t_far) & (t_far > 0)
        t = torch.where(hit, t_near.clamp_min(0.0), torch.full_like(t_near, float("inf")))
        out.append(t.amin(-1).clamp_max(max_range))
    return torch.cat(out, 0)


class RangeTable:
    """Precomputed wall ranges on a raster over ``bounds``; nearest-cell lookup.

    Args:
        bounds: ``(x_min, y_min, x_max, y_max)``.
        boxes: ``[W, 4]`` solid boxes (walls and the frame).
        n_rays: number of directions (see :func:`ray_directions`).
        max_range: cap of a reading.
        resolution: raster cell side.
    """

    def __init__(self, bounds, boxes: torch.Tensor, n_rays: int, max_range: float, resolution: float):
        if n_rays < 0:
            raise ValueError(f"n_rays must be >= 0, got {n_rays}")
        if not resolution > 0:
            raise ValueError(f"sensor resolution must be > 0, got {resolution}")
        self.x0, self.y0 = float(bounds[0]), float(bounds[1])
        self.resolution = float(resolution)
        self.nx = max(1, math.ceil((bounds[2] - bounds[0]) / resolution))
        self.ny = max(1, math.ceil((bounds[3] - bounds[1]) / resolution))
        xs = self.x0 + (torch.arange(self.nx, dtype=torch.float64) + 0.5) * resolution
        ys = self.y0 + (torch.arange(self.ny, dtype=torch.float64) + 0.5) * resolution
        # row-major over (y, x)
        grid = torch.stack(torch.meshgrid(ys, xs, indexing="ij")[::-1], -1).reshape(-1, 2)
        self.directions = ray_directions(n_rays, torch.float64)
        if n_rays:
            table = ray_distances(grid, boxes.to(torch.float64), self.directions, max_range)
        else:
            table = torch.zeros(grid.shape[0], 0, dtype=torch.float64)
        self.table = table  # [ny * nx, K]
        self.max_range = float(max_range)

    def to(self, device, dtype) -> "RangeTable":
        self.table = self.table.to(device=device, dtype=dtype)
        return self

    def cell_index(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """Flat raster index of the cell holding each position ``x, y`` (any shape): int64, same shape."""
        ix = ((x - self.x0) * (1.0 / self.resolution)).long().clamp(0, self.nx - 1)
        iy = ((y - self.y0) * (1.0 / self.resolution)).long().clamp(0, self.ny - 1)
        return iy * self.nx + ix

    def lookup(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """Readings ``[*S, K]`` at the raster cell holding each position ``x, y [*S]``."""
        idx = self.cell_index(x, y)
        return self.table[idx.reshape(-1)].reshape(*idx.shape, self.table.shape[-1])
