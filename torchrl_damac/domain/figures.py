"""Pictures of the domain knowledge: the lambda field of one goal over the map, with walls, and one
agent's suggested shortest path ("the path returned by A*") from a start to that goal.

``damac-figures lambda --out docs/img`` (:mod:`torchrl_damac.figures`) writes ``lambda_<scenario>.png``
per scenario through :func:`write_lambda_figures`.

The start is the spawn area's top-left corner and the goal the goal area's bottom-right corner (of
route 0), so the path shows the detour that the walls impose.
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from ..scenario import SCENARIOS, Scenario, get_scenario
from .fields import LambdaField

__all__ = ["corner_start_goal", "plot_lambda_field", "write_lambda_figures"]


def corner_start_goal(scenario: Scenario, route: int = 0) -> tuple[tuple[float, float], tuple[float, float]]:
    """Start at the top-left of the route's first spawn box, goal at the bottom-right of its last goal box
    (agent centres, i.e. boxes shrunk by the radius)."""
    r = scenario.agent_radius
    s, g = scenario.routes[route].spawn[0], scenario.routes[route].goal[-1]
    return (s[0] + r, s[3] - r), (g[2] - r, g[1] + r)


def plot_lambda_field(field: LambdaField, start, goal, ax=None):
    """Draw lambda for ``goal`` over the map, the walls, and the suggested path from ``start``.

    Returns ``(axes, path)`` with ``path`` the cell centres ``[L, 2]``.
    """
    import matplotlib.pyplot as plt

    from ..drawing import ABOVE_MAP, draw_scenario

    scenario, grid = field.scenario, field.grid
    if ax is None:
        width, height = scenario.size
        side = max(width, height)
        _, ax = plt.subplots(figsize=(1.2 + 6.0 * width / side, 0.6 + 6.0 * height / side))
    ny, nx = grid.shape
    (ox, oy), h = grid.origin, grid.resolution
    extent = (ox, ox + nx * h, oy, oy + ny * h)
    lam = np.ma.masked_invalid(field.lambda_grid(goal))
    cmap = plt.get_cmap("viridis").with_extremes(bad="#d9d9d9")  # blocked cells
    image = ax.imshow(lam, origin="lower", extent=extent, cmap=cmap, vmin=0.5, vmax=1.0,
                      interpolation="nearest", zorder=0)
    draw_scenario(ax, scenario, areas=None, floor=False, ticks=True)
    path = field.path(start, goal)
    ax.plot(path[:, 0], path[:, 1], "-", color="white", lw=3.0, solid_capstyle="round", zorder=ABOVE_MAP)
    ax.plot(path[:, 0], path[:, 1], "-o", color="#d62728", lw=1.6, ms=3.5, zorder=ABOVE_MAP)
    ax.plot(*start, "o", color="white", ms=11, mec="black", label="start", zorder=ABOVE_MAP)
    ax.plot(*goal, "*", color="gold", ms=18, mec="black", label="goal", zorder=ABOVE_MAP)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    cost = field.cost[int(field.free_index_of(goal)), int(field.free_index_of(start))]
    ax.set_title(f"{scenario.name}: lambda for one goal (cell {h:g}, {field.connectivity}-connected)\n"
                 f"suggested path: {len(path) - 1} moves, cost {cost:.3f}; C_max = {field.c_max:.3f}",
                 fontsize=10)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, fontsize=9, frameon=False)
    ax.figure.colorbar(image, ax=ax, fraction=0.046, pad=0.03, label="lambda = 1 - c / (2 C_max)")
    return ax, path


def write_lambda_figures(out, scenarios: Sequence[str | Scenario] | None = None,
                         resolution: float | None = None, connectivity: int = 8) -> list[tuple[Path, str]]:
    """Write ``out/lambda_<name>.png`` per scenario (default: every named map) on a grid of cell side
    ``resolution`` (default: the map's cell); returns ``[(path, description)]``, the description naming the
    start, the goal and the path's cell centres in world coordinates."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for scenario in (sorted(SCENARIOS) if scenarios is None else scenarios):
        scenario = get_scenario(scenario)
        field = LambdaField(scenario, resolution=resolution, connectivity=connectivity)
        start, goal = corner_start_goal(scenario)
        ax, path = plot_lambda_field(field, start, goal)
        target = out / f"lambda_{scenario.name}.png"
        ax.figure.savefig(target, dpi=110, bbox_inches="tight")
        plt.close(ax.figure)
        cells = " -> ".join(f"({x:.3f}, {y:.3f})" for x, y in path)
        moves = f"{len(path) - 1} moves: {cells}"
        written.append((target, f"{scenario.name}: start {start}, goal {goal}, {moves}"))
    return written


if __name__ == "__main__":  # the old entry point: say where it went rather than do nothing
    raise SystemExit(f"python -m {__spec__.name} is now damac-figures lambda --out DIR")
