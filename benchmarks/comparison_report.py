"""Summarise the algorithm comparison written by ``benchmarks/comparison_bottleneck.sh``.

Usage: ``python benchmarks/comparison_report.py FOLDER [--out DIR] [--until EPISODE]``: FOLDER holds run
directories ``<algo>_beta<beta>_seed<seed>`` or, at any depth, the app's multirun layout
``<env>/<algo>_beta<beta>/seed<seed>/`` (each run is read from its ``config.yaml``). Prints a markdown
table (per algorithm and beta, over seeds: the untrained greedy return, the highest smoothed greedy
return, the last evaluations' mean, the last 100 training episodes' return, the final success rate and
wall time), writes it to
``DIR/summary.md`` (DIR defaults to FOLDER), the greedy curves to ``DIR/curves.png`` and the training
curves to ``DIR/train_curves.png``. Runs are compared over the episodes every run has reached.
"""
from __future__ import annotations

import argparse
import re
import sys
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from learning_report import read_eval, read_train  # noqa: E402

from torchrl_damac.algorithms import ALGORITHMS  # noqa: E402
from torchrl_damac.analysis.metrics import highest_reward, mean_std  # noqa: E402
from torchrl_damac.analysis.plots import moving_average  # noqa: E402

RUN = re.compile(r"(?P<algo>[a-z]+)_beta(?P<beta>[0-9.]+)_seed(?P<seed>\d+)$")
TITLES = {name: cls.title for name, cls in ALGORITHMS.items()}


def _run_key(run: Path):
    """``(algorithm, beta, seed, scenario)`` of a run directory: from its ``config.yaml`` (the app writes one
    into every run), else from a ``<algo>_beta<beta>_seed<seed>`` name; ``None`` for neither."""
    import yaml

    if (run / "config.yaml").exists():
        config = yaml.safe_load((run / "config.yaml").read_text())
        algo, env = config["algo"], config["env"]
        return algo["name"], float(algo["beta"]), int(config["seed"]), env["name"]
    m = RUN.match(run.name)
    return (m["algo"], float(m["beta"]), int(m["seed"]), "bottleneck") if m else None


def _fmt(values, digits=0):
    m, s = mean_std(values)
    return f"{m:.{digits}f} ± {s:.{digits}f}"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--until", type=float, default=float("inf"))
    parser.add_argument("--window", type=int, default=3, help="moving average over evaluations")
    args = parser.parse_args(argv)
    out = args.out or args.folder
    out.mkdir(parents=True, exist_ok=True)
    runs, seeds, scenarios = defaultdict(list), {}, set()
    for run in sorted(p.parent for p in args.folder.rglob("eval.csv") if (p.parent / "train.csv").exists()):
        key = _run_key(run)
        if key is not None:
            runs[key[:2]].append(run)
            seeds[run] = key[2]
            scenarios.add(key[3])
    if not runs:
        raise SystemExit(f"comparison_report: no run directories (eval.csv, train.csv and config.yaml or an "
                         f"<algo>_beta<b>_seed<k> name) under {args.folder}")
    if len(scenarios) > 1:
        raise SystemExit(f"comparison_report: {args.folder} holds runs of several scenarios "
                         f"{sorted(scenarios)}; give one scenario's folder, e.g. "
                         f"{args.folder / sorted(scenarios)[0]}")
    scenario = scenarios.pop()
    reached = min(read_eval(r)[0][-1] for group in runs.values() for r in group)
    until = min(args.until, reached)
    lines = [f"Greedy evaluation: 8 fixed episodes every 50 training episodes; highest = max of the "
             f"{args.window}-evaluation moving average; last = mean of the last {args.window} evaluations; "
             f"train = mean return of the last 100 training episodes (sampling policy); all up to episode "
             f"{until:.0f}; mean ± std over seeds.", "",
             "| algorithm | beta | seeds | untrained greedy | highest greedy | last greedy | train (last 100) "
             "| success at end | wall min |", "|---|---|---|---|---|---|---|---|---|"]
    curves, train_curves = defaultdict(list), defaultdict(list)
    for algo in ALGORITHMS:
        for beta in sorted(b for a, b in runs if a == algo):
            group = runs[(algo, beta)]
            first, best, last, train, success, wall = [], [], [], [], [], []
            for run in group:
                episodes, returns, succ, seconds = read_eval(run, until)
                t_ep, t_ret = read_train(run, until)
                first.append(returns[0])
                best.append(highest_reward(returns, args.window))
                last.append(np.mean(returns[-args.window:]))
                train.append(np.mean(t_ret[-100:]))
                success.append(succ[-1])
                wall.append(seconds / 60)
                label = f"{TITLES[algo]}" + ("" if beta == 0 else " + λ" if beta == 1 else f" + {beta:g}λ")
                curves[label].append((episodes, returns))
                train_curves[label].append((t_ep, t_ret))
            lines.append(f"| {TITLES[algo]} | {beta:g} | {len(group)} | {_fmt(first)} | {_fmt(best)} | {_fmt(last)} "
                         f"| {_fmt(train)} | {_fmt(success, 2)} | {_fmt(wall, 1)} |")
    table = "\n".join(lines)
    print(table)
    (out / "summary.md").write_text(table + "\n")
    _plot(curves, out / "curves.png", "greedy evaluation return", args.window,
          f"{scenario}: greedy evaluation")
    _plot(train_curves, out / "train_curves.png", "training return (moving average of 50 episodes)", 50,
          f"{scenario}: training episodes")
    _final_heatmaps(runs, seeds, scenario, out / "heatmaps_by_algorithm.png")
    print(f"\nwritten: {out / 'summary.md'}, {out / 'curves.png'}, {out / 'train_curves.png'}, "
          f"{out / 'heatmaps_by_algorithm.png'}")


def _final_heatmaps(runs: dict, seeds: dict, scenario: str, path: Path) -> None:
    """Positions in each algorithm's last greedy evaluation (seed 0), beta = 0 and beta = 1 side by side."""
    from torchrl_damac.analysis.plots import plot_heatmaps
    from torchrl_damac.envs import SCENARIOS, get_scenario

    positions, labels = [], []
    for algo in ALGORITHMS:
        for beta in sorted(b for a, b in runs if a == algo):
            group = [r for r in runs[(algo, beta)] if seeds[r] == min(seeds[q] for q in runs[(algo, beta)])]
            files = sorted((group[0] / "trajectories").glob("eval_*.npy")) if group else []
            if files:
                positions.append(np.load(files[-1]))
                labels.append(f"{TITLES[algo]}{' + λ' if beta else ''}, ep {int(files[-1].stem.split('_')[1])}")
    if positions and scenario in SCENARIOS:  # a custom map's scenario is not registered
        plot_heatmaps(get_scenario(scenario), positions, labels, path,
                      note="greedy evaluation, first seed, last evaluation of each run")


def _plot(curves: dict, path: Path, ylabel: str, window: int, title: str) -> None:
    colours = dict(zip(TITLES.values(), plt.rcParams["axes.prop_cycle"].by_key()["color"]))
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for label, group in curves.items():
        length = min(len(r[1]) for r in group)
        x = np.asarray(group[0][0][:length])
        values = np.stack([moving_average(np.asarray(r[1][:length], dtype=float), window) for r in group])
        mean = values.mean(0)
        lo, hi = values.min(0), values.max(0)
        base = label.replace(" + λ", "")
        style = "-" if "λ" in label else "--"
        ax.plot(x, mean, style, color=colours.get(base), lw=1.5, label=f"{label} ({len(group)} seeds)")
        ax.fill_between(x, lo, hi, color=colours.get(base), alpha=0.12)
    ax.set_xlabel("training episodes")
    ax.set_ylabel(ylabel)
    ax.set_title(title + "\nmean over seeds, band: min to max; dashed: beta = 0, solid: + λ (beta = 1)", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
