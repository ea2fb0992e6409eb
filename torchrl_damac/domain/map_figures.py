"""Pictures of lambda on a :class:`~torchrl_damac.domain.walls.WallMap`: the field of one goal over the
grid, with the map's walls drawn from their own geometry (boxes, rotated segments), the agents and the
goal on top. :mod:`torchrl_damac.integrations.vmas` uses it beside VMAS's own render.
"""
from __future__ import annotations

import numpy as np

from ..drawing import ABOVE_MAP, WALL_COLOUR
from .fields import LambdaField
from .walls import WallMap, as_wall_map

__all__ = ["BLOCKED_COLOUR", "UNREACHABLE_COLOUR", "draw_walls", "lambda_image", "plot_map_lambda"]

#: cells no agent centre can be in (inside a wall inflated by the agent radius)
BLOCKED_COLOUR = (0.85, 0.85, 0.85, 1.0)
#: free cells from which the goal cannot be reached (lambda is the floor there)
UNREACHABLE_COLOUR = (0.93, 0.87, 0.80, 1.0)


def lambda_image(field: LambdaField, goal, cmap: str = "viridis") -> np.ndarray:
    """RGBA ``[ny, nx, 4]`` of lambda for the goal at ``goal`` (colour scale from the field's floor to 1),
    blocked cells in :data:`BLOCKED_COLOUR`, cells that cannot reach the goal in
    :data:`UNREACHABLE_COLOUR`."""
    import matplotlib.pyplot as plt

    lam, cost = field.lambda_grid(goal), field.cost_grid(goal)
    rgba = plt.get_cmap(cmap)((np.nan_to_num(lam, nan=1.0) - field.floor) / (1.0 - field.floor))
    rgba[np.isinf(cost)] = UNREACHABLE_COLOUR
    rgba[np.isnan(lam)] = BLOCKED_COLOUR
    return rgba


def draw_walls(ax, wall_map: WallMap, *, colour: str = WALL_COLOUR, inflated: bool = False) -> None:
    """Draw the map's boxes and segments on ``ax`` (``inflated``: also their outline grown by the agent
    radius, dashed, the region agent centres keep out of) and frame the axes on its bounds."""
    from matplotlib.patches import Polygon, Rectangle

    for x0, y0, x1, y1 in wall_map.boxes:
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor=colour, edgecolor=colour, lw=1.2,
                               zorder=ABOVE_MAP - 1))
    for seg in wall_map.segments:
        ax.add_patch(Polygon(seg.corners(), closed=True, facecolor=colour, edgecolor=colour, lw=1.6,
                             zorder=ABOVE_MAP - 1))
    if inflated:
        r = wall_map.agent_radius
        for x0, y0, x1, y1 in wall_map.boxes:
            ax.add_patch(Rectangle((x0 - r, y0 - r), x1 - x0 + 2 * r, y1 - y0 + 2 * r, fill=False,
                                   edgecolor=colour, lw=0.6, ls="--", zorder=ABOVE_MAP - 1))
        for seg in wall_map.segments:
            ax.add_patch(Polygon(seg.corners(r), closed=True, fill=False, edgecolor=colour, lw=0.6, ls="--",
                                 zorder=ABOVE_MAP - 1))
    x0, y0, x1, y1 = wall_map.bounds
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")


def plot_map_lambda(field: LambdaField, goal, *, agents=None, ax=None, title: str | None = None):
    """Draw lambda ``[ny, nx]`` for the goal at ``goal`` (world ``(x, y)``) over the map, its walls, the
    goal (a star) and optionally agents' positions ``[n, 2]`` (dots). Returns the axes.

    Blocked cells are grey; the colour scale runs from the field's floor to 1.
    """
    import matplotlib.pyplot as plt
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from matplotlib.patches import Patch

    wall_map, grid = as_wall_map(field.scenario), field.grid
    if ax is None:
        x0, y0, x1, y1 = wall_map.bounds
        side = max(x1 - x0, y1 - y0)
        _, ax = plt.subplots(figsize=(1.5 + 8.0 * (x1 - x0) / side, 0.8 + 8.0 * (y1 - y0) / side))
    ny, nx = grid.shape
    (ox, oy), h = grid.origin, grid.resolution
    ax.imshow(lambda_image(field, goal), origin="lower", extent=(ox, ox + nx * h, oy, oy + ny * h),
              interpolation="nearest", zorder=0)
    draw_walls(ax, wall_map, inflated=True)
    if agents is not None:
        agents = np.asarray(agents, dtype=np.float64).reshape(-1, 2)
        ax.plot(agents[:, 0], agents[:, 1], "o", color="white", mec="black", ms=8, label="agents",
                zorder=ABOVE_MAP)
    ax.plot(*goal, "*", color="gold", mec="black", ms=16, label="goal", zorder=ABOVE_MAP)
    default = f"{wall_map.name}: lambda for one goal (cell {h:g}, {field.connectivity}-connected)"
    ax.set_title(title or default, fontsize=10)
    handles = ax.get_legend_handles_labels()[0] + [
        Patch(facecolor=BLOCKED_COLOUR, edgecolor="grey", label="blocked cell"),
        Patch(facecolor=UNREACHABLE_COLOUR, edgecolor="grey", label="cannot reach the goal")]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=4, fontsize=8,
              frameon=False)
    scale = ScalarMappable(Normalize(field.floor, 1.0), cmap="viridis")
    ax.figure.colorbar(scale, ax=ax, fraction=0.046, pad=0.03, label="lambda")
    return ax
