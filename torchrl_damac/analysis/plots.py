"""Reward curves and trajectory heatmaps (paper Figs. 2-4), with matplotlib's Agg backend."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .metrics import effective_window, moving_average  # noqa: E402  (re-exported: moving_average)

from ..drawing import FLOOR_COLOUR, draw_scenario, legend_handles  # noqa: E402
from ..envs.scenario import Scenario  # noqa: E402

__all__ = ["moving_average", "heatmap_stages", "plot_reward_curve", "plot_heatmaps", "plot_curves_over_seeds",
           "plot_method_panels"]


def heatmap_stages(n_evaluations: int) -> list[tuple[str, int]]:
    """Which evaluations the heatmaps show (paper Figs. 3-4): first, middle and last, each once, as
    ``[(label, index)]``."""
    picks = {"(a) early": 0, "(b) middle": n_evaluations // 2, "(c) late": n_evaluations - 1}
    stages, seen = [], set()
    for stage, k in picks.items():
        if k not in seen:
            seen.add(k)
            stages.append((stage, k))
    return stages


def plot_reward_curve(train: dict, evaluation: dict, path: Path, title: str = "") -> Path:
    """Episode return (sum over agents and steps) against episodes: training and greedy evaluation."""
    fig, ax = plt.subplots(figsize=(6, 3.6))
    if len(train.get("episode", [])):
        ep, ret = np.asarray(train["episode"]), np.asarray(train["return"])
        ax.plot(ep, ret, color="tab:blue", alpha=0.25, lw=0.8, label="training episodes")
        ax.plot(ep, moving_average(ret, 10), color="tab:blue", lw=1.5, label="training (moving average)")
    if len(evaluation.get("episode", [])):
        ax.plot(evaluation["episode"], evaluation["return"], "o-", color="tab:red", ms=3, lw=1.2,
                label="greedy evaluation")
    return _finish_curve(fig, ax, path, "episode return (sum over agents and steps)", title)


def _finish_curve(fig, ax, path: Path, ylabel: str, title: str) -> Path:
    ax.set_xlabel("episodes (across parallel rollouts)")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_heatmaps(scenario: Scenario, positions: Sequence[np.ndarray], labels: Sequence[str], path: Path,
                  bins_per_unit: int = 24, note: str = "") -> Path:
    """One panel per stage: a 2D histogram of agent positions ``[..., 2]`` over the map (paper Figs. 3-4).

    Counts share one logarithmic colour scale and colour bar; cells never visited show the floor colour;
    walls are dark, spawn areas dashed blue, goal areas solid green. ``note`` goes under the title
    (e.g. that a short run had fewer than three distinct evaluations).
    """
    from matplotlib.colors import LogNorm

    x0, y0, x1, y1 = scenario.bounds
    bins = (max(1, int((x1 - x0) * bins_per_unit)), max(1, int((y1 - y0) * bins_per_unit)))
    hists = [np.histogram2d(np.asarray(p).reshape(-1, 2)[:, 0], np.asarray(p).reshape(-1, 2)[:, 1], bins=bins,
                            range=[[x0, x1], [y0, y1]])[0].T for p in positions]
    vmax = max(1.0, max(float(h.max()) for h in hists))
    norm = LogNorm(vmin=1.0, vmax=max(vmax, 1.0 + 1e-9))
    cmap = plt.get_cmap("viridis").with_extremes(bad=FLOOR_COLOUR)  # never visited: the floor colour
    width = (x1 - x0) / (y1 - y0)
    fig, axes = plt.subplots(1, len(positions), figsize=(2.6 * width * len(positions) + 1.3, 3.3),
                             squeeze=False)
    image = None
    for ax, hist, label in zip(axes[0], hists, labels):
        image = ax.imshow(np.ma.masked_less(hist, 1.0), origin="lower", extent=(x0, x1, y0, y1), cmap=cmap,
                          norm=norm, zorder=1, interpolation="nearest")
        draw_scenario(ax, scenario, areas="outline", floor=False)  # the counts' masked cells are the floor
        ax.set_title(label, fontsize=8)
    fig.colorbar(image, ax=axes[0].tolist(), shrink=0.85, pad=0.02).set_label(
        "visits per cell (log scale)", fontsize=7)
    if scenario.routes:  # a VMAS task has no spawn or goal areas to outline
        axes[0][0].legend(handles=legend_handles("outline", wall=False), loc="lower left", fontsize=6,
                          framealpha=0.8)
    title = f"{scenario.name}: agent positions in greedy evaluation episodes"
    fig.suptitle(title + (f"\n{note}" if note else ""), fontsize=9)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path


def plot_curves_over_seeds(curves: dict, path: Path, title: str = "", window: int = 5,
                           ylabel: str = "greedy evaluation return") -> Path:
    """Mean and standard deviation over seeds of evaluation returns, one line per label.

    ``curves[label]`` is a list (one per seed) of ``(episodes, returns)`` pairs sharing the episodes; each
    seed is smoothed over ``window`` evaluations clipped as the tables do (``metrics.effective_window``).
    """
    fig, ax = plt.subplots(figsize=(6, 3.6))
    for label, runs in curves.items():
        episodes = np.asarray(runs[0][0])
        length = min(len(r[1]) for r in runs)
        w = effective_window(window, length)
        values = np.stack([moving_average(np.asarray(r[1][:length]), w) for r in runs])
        mean, std = values.mean(0), values.std(0, ddof=1) if len(runs) > 1 else np.zeros(length)
        ax.plot(episodes[:length], mean, lw=1.5, label=f"{label} ({len(runs)} seeds)")
        ax.fill_between(episodes[:length], mean - std, mean + std, alpha=0.2)
    return _finish_curve(fig, ax, path, ylabel, title)


def plot_method_panels(panels: dict, path: Path, title: str = "", window: int = 5,
                       ylabel: str = "greedy evaluation return") -> Path:
    """The paper's Fig. 2: one panel per scenario, a mean curve with a ±1 std band (over seeds) per method.

    ``panels[panel_title][label]`` is a list (one per seed) of ``(episodes, returns)``; each seed's curve
    is smoothed with a trailing ``window`` first (clipped to the evaluations after the first, as the
    tables do: ``metrics.effective_window``), and the seeds are cut to the shortest.
    """
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 3.8), squeeze=False)
    colours = plt.get_cmap("tab10")
    labels = sorted({label for curves in panels.values() for label in curves})
    for ax, (panel, curves) in zip(axes[0], panels.items()):
        for label, runs in curves.items():
            length = min(len(r[1]) for r in runs)
            episodes = np.asarray(runs[0][0])[:length]
            w = effective_window(window, length)  # never longer than the evaluations after the first
            values = np.stack([moving_average(np.asarray(r[1][:length]), w) for r in runs])
            mean = values.mean(0)
            std = values.std(0, ddof=1) if len(runs) > 1 else np.zeros(length)
            colour = colours(labels.index(label) % 10)
            ax.plot(episodes, mean, lw=1.4, color=colour, label=f"{label} ({len(runs)})")
            ax.fill_between(episodes, mean - std, mean + std, color=colour, alpha=0.15, lw=0)
        ax.set_title(panel, fontsize=9)
        ax.set_xlabel("episodes (across parallel rollouts)")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, title="method (seeds)", title_fontsize=6)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
