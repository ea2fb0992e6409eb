"""Summarise runs of the training app: highest reward and episodes to 95% (paper Table I), curves over seeds.

Usage: ``python benchmarks/learning_report.py FOLDER [FOLDER ...] [--out DIR] [--until EPISODE]``: the
folders hold run directories named ``<scenario>_beta<beta>_seed<seed>``, as
``benchmarks/learning_bottleneck.sh`` writes them; runs of the same scenario and beta from several
folders are pooled. Prints markdown tables, writes them to ``DIR/summary.md`` (DIR defaults to the first
folder) and the curves to ``DIR/curves.png`` and ``DIR/train_curves.png``. Runs are compared over the
episodes every run has reached (at most ``--until``).
"""
from __future__ import annotations

import argparse
import csv
import re
from collections import defaultdict
from pathlib import Path

import numpy as np
from scipy.stats import mannwhitneyu

from torchrl_damac.analysis.metrics import episodes_to_fraction, highest_reward, mean_std
from torchrl_damac.analysis.plots import plot_curves_over_seeds


def read_eval(run: Path, until: float = float("inf")):
    with (run / "eval.csv").open() as f:
        rows = [r for r in csv.DictReader(f) if float(r["episode"]) <= until]
    episodes = np.array([float(r["episode"]) for r in rows])
    returns = np.array([float(r["return"]) for r in rows])
    success = np.array([float(r["success"]) for r in rows])
    with (run / "train.csv").open() as f:
        train = [r for r in csv.DictReader(f) if float(r["episode"]) <= until]
    wall = float(train[-1]["wall_time"]) if train else 0.0
    return episodes, returns, success, wall


def read_train(run: Path, until: float = float("inf")):
    """Training episodes and returns (stochastic policy, 8 parallel rollouts) from ``train.csv``."""
    with (run / "train.csv").open() as f:
        rows = [r for r in csv.DictReader(f) if float(r["episode"]) <= until]
    return np.array([float(r["episode"]) for r in rows]), np.array([float(r["return"]) for r in rows])


def write_run_figures(run: Path) -> None:
    """The reward curve, heatmaps and GIF of a run directory, as the Trainer draws them at a run's end."""
    from torchrl_damac.train.figures import redraw

    redraw(run)
    print(f"figures of the stopped run {run.name} written")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", type=Path, nargs="+")
    parser.add_argument("--out", type=Path, default=None, help="where summary.md and the curves go")
    parser.add_argument("--until", type=float, default=float("inf"), help="last episode to compare")
    parser.add_argument("--match", default=".*", help="only run directories whose name matches this regex")
    parser.add_argument("--window", type=int, default=5, help="moving average over evaluations")
    parser.add_argument("--hold", type=int, default=3, help="evaluations the curve must stay above the threshold")
    args = parser.parse_args(argv)
    out = args.out or args.folders[0]
    out.mkdir(parents=True, exist_ok=True)
    runs_found = sorted(p for folder in args.folders for p in folder.iterdir()
                        if (p / "eval.csv").exists() and re.fullmatch(args.match, p.name))
    groups, paths = defaultdict(list), {}
    for run in runs_found:
        m = re.match(r"(?P<scenario>.+)_beta(?P<beta>[0-9.]+)_seed(?P<seed>\d+)$", run.name)
        if m:
            key, seed = (m["scenario"], float(m["beta"])), int(m["seed"])
            if (key, seed) in paths:
                raise SystemExit(f"two runs of {run.name}: {paths[key, seed]} and {run}")
            paths[key, seed] = run
            groups[key].append((seed, read_eval(run, args.until)))
    if not groups:
        raise SystemExit(f"no runs with eval.csv under {[str(f) for f in args.folders]}")
    for run in runs_found:
        if not (run / "heatmaps.png").exists():  # a run stopped before its end: draw its figures now
            write_run_figures(run)
    # compare every run over the episodes all runs reached
    common = min(len(ep) for runs in groups.values() for _, (ep, *_rest) in runs)
    best_over_all = max(highest_reward(r[:common], args.window) for runs in groups.values() for _, (_, r, _, _) in runs)
    first_episodes = next(iter(groups.values()))[0][1][0]
    # evaluations fall on the first whole batch of rollouts past each multiple of the interval (0, 104, 200, ...)
    span = (first_episodes[-1] - first_episodes[0]) / max(len(first_episodes) - 1, 1)
    interval = f"{span:.0f} episodes (on average)" if len(first_episodes) > 1 else "run"
    lines = [
        f"Evaluation: greedy, 8 fixed-seed episodes every {interval}; smoothing over {args.window} evaluations; "
        f"compared up to episode {int(next(iter(groups.values()))[0][1][0][common - 1])}.",
        "",
        "| scenario | beta | seeds | highest reward (mean ± std) | episodes to 95% of own best (per seed) "
        "| episodes to 90% of best over all runs (per seed) | final success | wall time per run to there (min) |",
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
    (out / "summary.md").write_text(table + "\n")
    path = plot_curves_over_seeds(curves, out / "curves.png",
                                  title="greedy evaluation, moving average over 5; mean ± std over seeds",
                                  window=args.window)
    print(f"curves written to {path}")
    # training returns: every episode, far less noisy than 8 greedy episodes per evaluation
    train_curves, n_train = {}, None
    for (scenario, beta), runs in sorted(groups.items()):
        data = [read_train(paths[(scenario, beta), seed], args.until) for seed, _ in runs]
        train_curves[f"{scenario} beta={beta:g}"] = data
        n = min(len(ep) for ep, _ in data)
        n_train = n if n_train is None else min(n_train, n)
    train_curves = {k: [(ep[:n_train], r[:n_train]) for ep, r in v] for k, v in train_curves.items()}
    path = plot_curves_over_seeds(train_curves, out / "train_curves.png",
                                  title="training return, moving average over 200 episodes; mean ± std over seeds",
                                  window=200, ylabel="training episode return")
    print(f"training curves written to {path}")
    bins = _bins(n_train)
    lines = ["", "| scenario | beta | seeds | mean training return, episodes " + " | ".join(
        f"{a + 1}-{b}" for a, b in bins) + " |", "|---|---|---|" + "---|" * len(bins)]
    per_seed = ["", "Per seed (same bins):", ""]
    for (label, data), (_, runs) in zip(train_curves.items(), sorted(groups.items())):
        scenario, beta = label.split(" beta=")
        cells = []
        for a, b in bins:
            m, s = mean_std([r[a:b].mean() for _, r in data])
            cells.append(f"{m:.1f} ± {s:.1f}")
        lines.append(f"| {scenario} | {beta} | {len(data)} | " + " | ".join(cells) + " |")
        for (seed, _), (_, r) in zip(runs, data):
            per_seed.append(f"- {scenario} beta={beta} seed {seed}: "
                            + ", ".join(f"{r[a:b].mean():.1f}" for a, b in bins))
    lines += per_seed + _beta_tests(train_curves, bins)
    extra = "\n".join(lines)
    print(extra)
    with (out / "summary.md").open("a") as f:
        f.write(extra + "\n")


def _beta_tests(train_curves: dict, bins) -> list[str]:
    """Per bin, a two-sided Mann-Whitney U test of each beta > 0 against beta = 0 of the same scenario,
    over the per-seed mean training returns (scipy)."""
    by_scenario = defaultdict(dict)
    for label, data in train_curves.items():
        scenario, beta = label.split(" beta=")
        by_scenario[scenario][float(beta)] = [[r[a:b].mean() for a, b in bins] for _, r in data]
    lines = []
    for scenario, betas in by_scenario.items():
        if 0.0 not in betas:
            continue
        for beta in sorted(b for b in betas if b > 0):
            tests = [mannwhitneyu([seed[k] for seed in betas[beta]], [seed[k] for seed in betas[0.0]],
                                  alternative="two-sided") for k in range(len(bins))]
            lines.append(f"- {scenario} beta={beta:g} against beta=0, two-sided Mann-Whitney U (p) per bin: "
                         + ", ".join(f"{t.statistic:g} ({t.pvalue:.3f})" for t in tests))
    return ["", "Seeds of beta > 0 against beta = 0 (same bins):", "", *lines] if lines else []


def _bins(n: int, count: int = 5):
    edges = np.linspace(0, n, count + 1).astype(int)
    return list(zip(edges[:-1], edges[1:]))


if __name__ == "__main__":
    main()
