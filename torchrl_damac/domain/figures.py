"""Pictures of the domain knowledge: the lambda field of one goal over the map, with walls, and one
agent's suggested shortest path ("the path returned by A*") from a start to that goal.

Usage::

    python -m torchrl_damac.domain.figures --out docs/img            # lambda_<scenario>.png per scenario
    python -m torchrl_damac.domain.figures --out /tmp --resolution 0.125 --scenarios bottleneck

The start is the spawn area's top-left corner and the goal the goal area's bottom-right corner (of
route 0), so the path shows the detour that the walls impose. Each path is also printed as cell
centres in world coordinates.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..scenario import SCENARIOS, Scenario, get_scenario
from .fields import LambdaField

__all__ = ["corner_start_goal", "plot_lambda_field", "main"]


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
    from matplotlib.patches import Rectangle

    scenario, grid = field.scenario, field.grid
    if ax is None:
        width, height = scenario.size
        side = max(width, height)
        _, ax = plt.subplots(figsize=(1.2 + 6.0 * width / side, 0.6 + 6.0 * height / side))
    ny, nx = grid.shape
    (ox, oy), h = grid.origin, grid.resolution
    extent = (ox, ox + nx * h, oy, oy + ny * h)
    lam = np.ma.masked_invalid(field.lambda_grid(goal))
    cmap = plt.get_cmap("viridis").copy()
    cmap.set_bad("#d9d9d9")  # blocked cells
    image = ax.imshow(lam, origin="lower", extent=extent, cmap=cmap, vmin=0.5, vmax=1.0,
                      interpolation="nearest")
    for x0, y0, x1, y1 in scenario.wall_boxes:
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor="#3c3c46", edgecolor="none"))
    path = field.path(start, goal)
    ax.plot(path[:, 0], path[:, 1], "-", color="white", lw=3.0, solid_capstyle="round")
    ax.plot(path[:, 0], path[:, 1], "-o", color="#d62728", lw=1.6, ms=3.5)
    ax.plot(*start, "o", color="white", ms=11, mec="black", label="start")
    ax.plot(*goal, "*", color="gold", ms=18, mec="black", label="goal")
    x0, y0, x1, y1 = scenario.bounds
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    cost = field.cost[int(field.free_index_of(goal)), int(field.free_index_of(start))]
    ax.set_title(f"{scenario.name}: lambda for one goal (cell {h:g}, {field.connectivity}-connected)\n"
                 f"suggested path: {len(path) - 1} moves, cost {cost:.3f}; C_max = {field.c_max:.3f}",
                 fontsize=10)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, fontsize=9, frameon=False)
    ax.figure.colorbar(image, ax=ax, fraction=0.046, pad=0.03, label="lambda = 1 - c / (2 C_max)")
    return ax, path


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/img"), help="output folder")
    parser.add_argument("--scenarios", nargs="+", default=sorted(SCENARIOS), help="scenario names")
    parser.add_argument("--resolution", type=float, default=None,
                        help="grid cell side (default: the map's cell)")
    parser.add_argument("--connectivity", type=int, default=8, choices=(4, 8))
    args = parser.parse_args(argv)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    args.out.mkdir(parents=True, exist_ok=True)
    for name in args.scenarios:
        scenario = get_scenario(name)
        field = LambdaField(scenario, resolution=args.resolution, connectivity=args.connectivity)
        start, goal = corner_start_goal(scenario)
        ax, path = plot_lambda_field(field, start, goal)
        target = args.out / f"lambda_{name}.png"
        ax.figure.savefig(target, dpi=110, bbox_inches="tight")
        plt.close(ax.figure)
        cells = " -> ".join(f"({x:.3f}, {y:.3f})" for x, y in path)
        print(f"{name}: start {start}, goal {goal}, {len(path) - 1} moves: {cells}")
        print(f"wrote {target}")


if __name__ == "__main__":
    main()
