"""Summarise runs of the training app: highest reward and episodes to 95% (paper Table I), curves over seeds.

Usage: ``python benchmarks/learning_report.py benchmarks/results/learning`` (the folder holding run
directories named ``<scenario>_beta<beta>_seed<seed>``, as ``benchmarks/learning_bottleneck.sh``
writes them). Prints a markdown table, writes it to ``summary.md`` and the curves to ``curves.png``.
Curves are compared over the episodes every run of a group has reached.
"""
from __future__ import annotations

import argparse
import csv
import re
from collections import defaultdict
from pathlib import Path

import numpy as np

from torchrl_damac.analysis.metrics import episodes_to_fraction, highest_reward, mean_std
from torchrl_damac.analysis.plots import plot_curves_over_seeds


def read_eval(run: Path):
    with (run / "eval.csv").open() as f:
        rows = list(csv.DictReader(f))
    episodes = np.array([float(r["episode"]) for r in rows])
    returns = np.array([float(r["return"]) for r in rows])
    success = np.array([float(r["success"]) for r in rows])
    with (run / "train.csv").open() as f:
        train = list(csv.DictReader(f))
    wall = float(train[-1]["wall_time"]) if train else 0.0
    return episodes, returns, success, wall


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path)
    parser.add_argument("--window", type=int, default=5, help="moving average over evaluations")
    parser.add_argument("--hold", type=int, default=3, help="evaluations the curve must stay above the threshold")
    args = parser.parse_args(argv)
    groups = defaultdict(list)
    for run in sorted(p for p in args.folder.iterdir() if (p / "eval.csv").exists()):
        m = re.match(r"(?P<scenario>.+)_beta(?P<beta>[0-9.]+)_seed(?P<seed>\d+)$", run.name)
        if m:
            groups[(m["scenario"], float(m["beta"]))].append((int(m["seed"]), read_eval(run)))
    if not groups:
        raise SystemExit(f"no runs with eval.csv under {args.folder}")
    # compare every run over the episodes all runs reached
    common = min(len(ep) for runs in groups.values() for _, (ep, *_rest) in runs)
    best_over_all = max(highest_reward(r[:common], args.window) for runs in groups.values() for _, (_, r, _, _) in runs)
    lines = [
        f"Evaluation: greedy, 8 fixed-seed episodes every 200 episodes; smoothing over {args.window} evaluations; "
        f"compared up to episode {int(next(iter(groups.values()))[0][1][0][common - 1])}.",
        "",
        "| scenario | beta | seeds | highest reward (mean ± std) | episodes to 95% of own best (per seed) "
        "| episodes to 90% of best over all runs (per seed) | final success | wall time per run (min) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    curves = {}
    for (scenario, beta), runs in sorted(groups.items()):
        runs.sort()
        highs, to95, to90, succ, walls = [], [], [], [], []
        for _, (ep, ret, suc, wall) in runs:
            ep, ret = ep[:common], ret[:common]
            own = highest_reward(ret, args.window)
            highs.append(own)
            to95.append(episodes_to_fraction(ep, ret, 0.95, own, args.window, args.hold))
            to90.append(episodes_to_fraction(ep, ret, 0.90, best_over_all, args.window, args.hold))
            succ.append(suc[common - 1])
            walls.append(wall / 60)
        m, s = mean_std(highs)
        fmt = lambda xs: ", ".join("not reached" if x is None else f"{x:.0f}" for x in xs)  # noqa: E731
        lines.append(f"| {scenario} | {beta:g} | {len(runs)} | {m:.1f} ± {s:.1f} | {fmt(to95)} | {fmt(to90)} | "
                     f"{', '.join(f'{x:.2f}' for x in succ)} | {', '.join(f'{w:.0f}' for w in walls)} |")
        curves[f"{scenario} beta={beta:g}"] = [(ep[:common], ret[:common]) for _, (ep, ret, _, _) in runs]
    table = "\n".join(lines)
    print(table)
    (args.folder / "summary.md").write_text(table + "\n")
    path = plot_curves_over_seeds(curves, args.folder / "curves.png",
                                  title="DAMAC with and without lambda, greedy evaluation (mean ± std over seeds)",
                                  window=args.window)
    print(f"curves written to {path}")


if __name__ == "__main__":
    main()
