"""Draw the scenario layouts (the paper's Fig. 1): walls, spawn and goal areas, a sample episode's start.

``damac-figures layout --out docs/img`` (:mod:`torchrl_damac.figures`) writes ``scenarios.png`` with one
panel per scenario through :func:`write_layouts`.
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from ..drawing import ABOVE_MAP, draw_scenario, legend_handles  # noqa: E402
from ..scenario import SCENARIOS, Scenario, get_scenario  # noqa: E402
from .render import AGENT_COLOURS  # noqa: E402
from .world import NavigationWorld  # noqa: E402

__all__ = ["FIG1_ORDER", "draw_layout", "write_layouts"]

#: the paper's Fig. 1 order; any other map follows, by name
FIG1_ORDER = ("crossing_corridor", "bottleneck", "open_room")


def draw_layout(ax, scenario: Scenario, seed: int = 0) -> None:
    """Draw walls, each route's spawn area (filled) and goal area (hatched), and a sampled start."""
    draw_scenario(ax, scenario, areas="filled")
    world = NavigationWorld(scenario, n_rays=0, dtype=torch.float64)
    start, goal = world.sample_episode(1, torch.Generator().manual_seed(seed))
    colours = AGENT_COLOURS[np.arange(scenario.n_agents) % len(AGENT_COLOURS)] / 255.0
    for i in range(scenario.n_agents):
        (sx, sy), (gx, gy) = start[0, i].tolist(), goal[0, i].tolist()
        ax.plot([sx, gx], [sy, gy], color=colours[i], lw=0.8, ls=":", zorder=ABOVE_MAP)
        ax.add_patch(Circle((sx, sy), scenario.agent_radius, color=colours[i], zorder=ABOVE_MAP + 1))
        ax.add_patch(Circle((gx, gy), 0.45 * scenario.agent_radius, color=colours[i], zorder=ABOVE_MAP + 1))
    ax.set_title(f"{scenario.name}: {scenario.n_agents} agents, {scenario.max_steps} steps")


def write_layouts(out, scenarios: Sequence[str | Scenario] | None = None, seed: int = 0) -> Path:
    """Write ``out/scenarios.png``: one panel per scenario (default: every named map, in
    :data:`FIG1_ORDER`), each with the start sampled from ``seed``; returns its path."""
    if scenarios is None:
        scenarios = sorted(SCENARIOS, key=lambda name: (FIG1_ORDER.index(name) if name in FIG1_ORDER
                                                         else len(FIG1_ORDER), name))
    scenarios = [get_scenario(s) for s in scenarios]
    widths = [s.size[0] for s in scenarios]
    height = max(s.size[1] for s in scenarios)
    fig, axes = plt.subplots(1, len(scenarios), figsize=(3.2 * sum(widths) / height + 1, 3.8),
                             gridspec_kw={"width_ratios": widths})
    for ax, scenario in zip(np.atleast_1d(axes), scenarios):
        draw_layout(ax, scenario, seed=seed)
    routes = max(len(s.routes) for s in scenarios)
    handles = legend_handles("filled", routes=routes)
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=7, frameon=False)
    fig.suptitle("Agents (large discs) and their goals (small discs of the same colour), one sampled start",
                 fontsize=9)
    fig.tight_layout(rect=(0, 0.07, 1, 0.95))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "scenarios.png"
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


if __name__ == "__main__":  # the old entry point: say where it went rather than do nothing
    raise SystemExit(f"python -m {__spec__.name} is now damac-figures layout --out DIR")
