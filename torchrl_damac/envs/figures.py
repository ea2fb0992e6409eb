"""Draw the scenario layouts (the paper's Fig. 1): walls, spawn and goal areas, a sample episode's start.

Run ``python -m torchrl_damac.envs.figures --out docs/img`` (or ``damac-figures``); it writes
``scenarios.png`` with one panel per scenario and prints where the picture is.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from matplotlib.patches import Circle, Patch, Rectangle  # noqa: E402

from .render import AGENT_COLOURS  # noqa: E402
from ..scenario import SCENARIOS, Scenario, get_scenario  # noqa: E402
from .world import NavigationWorld  # noqa: E402

__all__ = ["draw_layout", "main"]

_AREA_STYLES = ({"facecolor": "#cfe3f7", "hatch": None}, {"facecolor": "#fde2c8", "hatch": None})


def draw_layout(ax, scenario: Scenario, seed: int = 0) -> None:
    """Draw walls, each route's spawn area (filled) and goal area (hatched), and a sampled start."""
    x0, y0, x1, y1 = scenario.bounds
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor="#f5f5f0", edgecolor="none", zorder=0))
    for k, route in enumerate(scenario.routes):
        style = _AREA_STYLES[k % len(_AREA_STYLES)]
        for bx0, by0, bx1, by1 in route.spawn:
            ax.add_patch(Rectangle((bx0, by0), bx1 - bx0, by1 - by0, facecolor=style["facecolor"],
                                   edgecolor="none", zorder=1))
        for bx0, by0, bx1, by1 in route.goal:
            ax.add_patch(Rectangle((bx0, by0), bx1 - bx0, by1 - by0, facecolor="none", hatch="///",
                                   edgecolor=style["facecolor"], linewidth=0, zorder=2))
    for bx0, by0, bx1, by1 in scenario.wall_boxes:
        ax.add_patch(Rectangle((bx0, by0), bx1 - bx0, by1 - by0, facecolor="#3c3c46", edgecolor="none",
                               zorder=3))
    world = NavigationWorld(scenario, n_rays=0, dtype=torch.float64)
    start, goal = world.sample_episode(1, torch.Generator().manual_seed(seed))
    colours = AGENT_COLOURS[np.arange(scenario.n_agents) % len(AGENT_COLOURS)] / 255.0
    for i in range(scenario.n_agents):
        (sx, sy), (gx, gy) = start[0, i].tolist(), goal[0, i].tolist()
        ax.plot([sx, gx], [sy, gy], color=colours[i], lw=0.8, ls=":", zorder=4)
        ax.add_patch(Circle((sx, sy), scenario.agent_radius, color=colours[i], zorder=5))
        ax.add_patch(Circle((gx, gy), 0.45 * scenario.agent_radius, color=colours[i], zorder=5))
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(f"{scenario.name}: {scenario.n_agents} agents, {scenario.max_steps} steps")


def main(argv=None) -> None:
    """``damac-figures``: write ``scenarios.png``. Returns nothing: a console script exits with what its
    function returns, so a returned path would be exit status 1."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/img", help="folder for scenarios.png")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sampled episode start")
    args = parser.parse_args(argv)
    first = ("crossing_corridor", "bottleneck", "open_room")  # the paper's Fig. 1 order, then any added map
    names = sorted(SCENARIOS, key=lambda name: (first.index(name) if name in first else len(first), name))
    scenarios = [get_scenario(name) for name in names]
    widths = [s.size[0] for s in scenarios]
    height = max(s.size[1] for s in scenarios)
    fig, axes = plt.subplots(1, len(scenarios), figsize=(3.2 * sum(widths) / height + 1, 3.8),
                             gridspec_kw={"width_ratios": widths})
    for ax, scenario in zip(np.atleast_1d(axes), scenarios):
        draw_layout(ax, scenario, seed=args.seed)
    fig.legend(handles=[Patch(facecolor="#3c3c46", label="wall"),
                        Patch(facecolor=_AREA_STYLES[0]["facecolor"], label="spawn area (route 1)"),
                        Patch(facecolor="none", hatch="///", edgecolor=_AREA_STYLES[0]["facecolor"],
                              label="goal area (route 1)"),
                        Patch(facecolor=_AREA_STYLES[1]["facecolor"], label="spawn area (route 2)"),
                        Patch(facecolor="none", hatch="///", edgecolor=_AREA_STYLES[1]["facecolor"],
                              label="goal area (route 2)")],
               loc="lower center", ncol=5, fontsize=7, frameon=False)
    fig.suptitle("Agents (large discs) and their goals (small discs of the same colour), one sampled start",
                 fontsize=9)
    fig.tight_layout(rect=(0, 0.07, 1, 0.95))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "scenarios.png"
    fig.savefig(path, dpi=130)
    plt.close(fig)
    print(f"scenario layouts written to {path.resolve()}")


if __name__ == "__main__":
    main()
