"""Compare any set of ``damac-train`` runs: a multirun, several of them, single runs, or a mix.

The runs are grouped by the settings that tell them apart: every key of their ``config.yaml`` whose value
differs between runs (except the seed, which is what a group's runs replicate, the scenario, which gives
each its own table, and the keys that do not change what a run learns: :data:`IGNORED_KEYS`), or the keys
you name (``by``). For the groups, :func:`compare_runs` writes what the reproduction writes for its fixed
protocol:

* ``comparison.md``: per scenario, each group's seeds, final and highest greedy return (the per-seed
  highest with rliable's 95% interval), final greedy success, episodes and wall time to greedy success
  >= 0.5; then every group against the baseline group on the verdict table's three per-seed scores, with
  the effect's interval, P(X better) and exact p-values (:mod:`~torchrl_damac.analysis.verdicts`);
* ``curves.png``: greedy return and success over training, mean and std over each group's seeds;
* ``results.json``: the marl-eval raw-data file (one environment per scenario, groups as algorithms);
* ``runs.csv``: which run went into which group.

``damac-compare multirun/2026-12-18_10-00-00 --out comparison`` runs it from the shell; in Python,
:func:`group_runs` gives the groups and :func:`compare_runs` writes the files.
"""
from __future__ import annotations

import argparse
import csv
import dataclasses
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from .metrics import summarise_times, time_to_success
from .runs import Run, find_runs

__all__ = ["IGNORED_KEYS", "RunGroups", "flat_config", "group_runs", "compare_runs", "comparison_markdown",
           "main"]

#: keys that tell runs apart without changing what they learn (or that are the comparison's own axes)
IGNORED_KEYS = ("seed", "resume", "device", "env.name", "train.threads", "train.progress", "train.figures",
                "train.num_seeds", "train.checkpoint_every", "train.checkpoint_buffer",
                "train.keep_checkpoints", "train.keep_best", "train.log_video", "train.callbacks")
_IGNORED_PREFIXES = ("logger.",)


def _frozen(value):
    """Lists (routes: ``[[spawn, goal], ...]``) as tuples, so that values compare and hash."""
    return tuple(_frozen(v) for v in value) if isinstance(value, list) else value


def flat_config(run_dir) -> dict[str, Any]:
    """A run's ``config.yaml`` as ``{"algo.beta": 1.0, ...}`` (dotted keys, leaf values)."""
    from omegaconf import OmegaConf

    def flatten(tree: Mapping, prefix: str = "") -> dict[str, Any]:
        out = {}
        for key, value in tree.items():
            if isinstance(value, Mapping):
                out.update(flatten(value, f"{prefix}{key}."))
            else:
                out[f"{prefix}{key}"] = _frozen(value)
        return out

    return flatten(OmegaConf.to_container(OmegaConf.load(Path(run_dir) / "config.yaml")))


def _differing_keys(configs: Sequence[Mapping[str, Any]]) -> list[str]:
    """The keys whose values differ between the configs that have them, minus the ignored ones (a key only
    some configs have, as a setting of one algorithm or one added since older runs, differs only if those
    configs disagree on it)."""
    every = set.union(*(set(c) for c in configs))
    keys = [k for k in sorted(every) if len({repr(c[k]) for c in configs if k in c}) > 1]
    return [k for k in keys if k not in IGNORED_KEYS and not k.startswith(_IGNORED_PREFIXES)]


def _without_implied(configs: Sequence[Mapping[str, Any]], keys: Sequence[str]) -> list[str]:
    """``keys`` less those the algorithm implies: where ``algo.name`` differs, a key that is constant among
    the runs of each algorithm (``algo.max_grad_norm``: MADDPG's 0.5, DAMAC's None) says nothing more."""
    if "algo.name" not in keys:
        return list(keys)

    def implied(key):
        values: dict[str, set] = {}
        for c in configs:
            values.setdefault(c["algo.name"], set()).add(repr(c.get(key)))
        return all(len(v) == 1 for v in values.values())

    return ["algo.name"] + [k for k in keys if k != "algo.name" and not implied(k)]


def _label(config: Mapping[str, Any], keys: Sequence[str]) -> str:
    """``"algo.name=maac, algo.tau=0.005"``: the config's values of ``keys`` (those it has)."""
    return ", ".join(f"{k}={config[k]}" for k in keys if k in config) or "all runs"


@dataclass
class RunGroups:
    """Runs grouped for a comparison.

    Attributes:
        keys: the config keys the groups differ in (``[]``: one group, ``"all runs"``).
        groups: ``{label: runs}``, label ``"algo.beta=1.0, algo.tau=0.005"``; each run's ``method`` is set
            to its group's label, so the analysis tables and the marl-eval file name the groups.
        baseline: the label the others are compared with.
    """

    keys: list[str]
    groups: dict[str, list[Run]]
    baseline: str

    @property
    def runs(self) -> list[Run]:
        return [r for runs in self.groups.values() for r in runs]


def group_runs(paths: Iterable, by: Sequence[str] | None = None, baseline: str | None = None) -> RunGroups:
    """The runs found under ``paths`` (run directories or folders holding them, at any depth), grouped by
    the config keys that differ between them, or by the keys ``by``.

    ``baseline``: the label of the group the others are compared with (default: the first label, sorted).
    Raises ``ValueError`` for a path without runs, an unknown key in ``by``, two runs of one group and
    scenario with the same seed (name a key that tells them apart in ``by``), or an unknown baseline.
    """
    runs, configs = [], []
    for path in map(Path, paths):
        found = find_runs(path) if path.is_dir() else []
        if not found:
            raise ValueError(f"{path} holds no run of damac-train "
                             "(a directory with config.yaml and eval.csv)")
        for run in found:
            if run.path not in {r.path for r in runs}:
                runs.append(run)
                configs.append(flat_config(run.path))
    if by is None:
        keys = _without_implied(configs, _differing_keys(configs))
    else:
        keys = list(by)
        known = set.union(*(set(c) for c in configs))
        for key in keys:
            if key not in known:
                raise ValueError(f"no run has the config key {key!r}; the runs' keys are {sorted(known)}")
    groups: dict[str, list[Run]] = {}
    seen: dict[tuple[str, str, int], Path] = {}
    for run, config in zip(runs, configs):
        label = _label(config, keys)
        where = (label, run.scenario, run.seed)
        if where in seen:
            raise ValueError(f"two runs of group {label!r} on {run.scenario} with seed {run.seed}: "
                             f"{seen[where]} and {run.path}; name the key that tells them apart (by=...)")
        seen[where] = run.path
        groups.setdefault(label, []).append(dataclasses.replace(run, method=label))
    groups = {label: sorted(groups[label], key=lambda r: (r.scenario, r.seed)) for label in sorted(groups)}
    if baseline is None:
        baseline = next(iter(groups))
    elif baseline not in groups:
        raise ValueError(f"baseline {baseline!r} is not a group; the groups are {list(groups)}")
    return RunGroups(keys, groups, baseline)


def _mean(values, digits: int) -> str:
    return f"{np.mean(values):.{digits}f} ± {np.std(values, ddof=1) if len(values) > 1 else 0.0:.{digits}f}"


def comparison_markdown(groups: RunGroups, reps: int = 2000, min_seeds: int = 5) -> str:
    """``comparison.md``: the groups' summary per scenario, then the verdict table of every group against
    the baseline (see the module docstring)."""
    from .aggregate import central_interval, display_digits
    from .metrics import per_run_highest
    from .verdicts import Claim, decide, verdict_markdown

    keys = ", ".join(groups.keys) if groups.keys else "none (one group)"
    lines = ["# Comparison", "", f"Groups by the config keys that differ between the runs: {keys}. "
             f"Baseline: **{groups.baseline}**.", ""]
    scenarios = sorted({r.scenario for r in groups.runs})
    for scenario in scenarios:
        cells = {label: [r for r in runs if r.scenario == scenario] for label, runs in groups.groups.items()}
        cells = {label: runs for label, runs in cells.items() if runs}
        highest = {label: per_run_highest([r.returns for r in runs]) for label, runs in cells.items()}
        central = central_interval(highest, reps=reps)
        digits = display_digits(np.concatenate([np.asarray(v, float) for v in highest.values()]))
        lines += [f"## {scenario}", "",
                  "| group | seeds | episodes | final greedy return | highest greedy return (mean ± std) | "
                  "IQM (4+ seeds) or mean [95% CI] | final greedy success | episodes to success >= 0.5 | "
                  "wall time (min) |", "|" + "---|" * 9]
        for label, runs in cells.items():
            events = [time_to_success(r.episodes, r.success, 0.5) for r in runs]
            walls = [r.wall_time[-1] / 60 for r in runs if r.wall_time is not None and len(r.wall_time)]
            lines.append("| " + " | ".join([
                label, ", ".join(str(r.seed) for r in runs),
                "/".join(sorted({f"{r.episodes[-1]:.0f}" for r in runs})),
                _mean([r.returns[-1] for r in runs], digits), _mean(highest[label], digits),
                central[label].format(digits),
                f"{np.mean([np.mean(r.success[-3:]) for r in runs]):.2f}",
                str(summarise_times([e.episodes for e in events], [e.censored for e in events])),
                f"{np.mean(walls):.1f}" if walls else "-"]) + " |")
        unfinished = [r for runs in cells.values() for r in runs if not r.finished]
        if unfinished:
            lines += ["", f"**{len(unfinished)} run(s) unfinished**, entered as they stand: "
                      + ", ".join(str(r.path) for r in unfinished)]
        lines += ["", "Final greedy return: the last evaluation. Highest: each seed's maximum of its curve "
                  "smoothed over 5 evaluations. Final success: the mean of the last 3 evaluations. Episodes "
                  "to success: the Kaplan-Meier median (seeds that got there / seeds).", ""]

    budget = {label: {r.target_episodes for r in runs} for label, runs in groups.groups.items()}
    others = [label for label in groups.groups if label != groups.baseline]
    compared = [label for label in others if budget[label] == budget[groups.baseline]]

    def claims(labels):
        return [Claim("X better than the baseline", label, groups.baseline, min_seeds)
                for label in compared if label in labels and groups.baseline in labels]

    results = decide({"these runs": groups.runs}, reps=reps, claims=claims)
    if results:
        table = verdict_markdown(results, "Each group against the baseline").split("\n", 1)[1]
        lines += ["# Each group against the baseline", table]
    skipped = [label for label in others if label not in compared]
    if skipped:
        lines += ["", "Not compared with the baseline (another training budget, train.episodes): "
                  + "; ".join(skipped) + ". Compare runs of one budget (or give --baseline)."]
    return "\n".join(lines)


def _plot(groups: RunGroups, path: Path) -> Path:
    """``curves.png``: one column per scenario, greedy return above, greedy success below."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .metrics import effective_window, moving_average

    scenarios = sorted({r.scenario for r in groups.runs})
    fig, axes = plt.subplots(2, len(scenarios), figsize=(5.4 * len(scenarios), 6.4), squeeze=False)
    colours = plt.get_cmap("tab10")
    for col, scenario in enumerate(scenarios):
        for k, (label, runs) in enumerate(groups.groups.items()):
            runs = [r for r in runs if r.scenario == scenario]
            if not runs:
                continue
            length = min(len(r.episodes) for r in runs)
            episodes = runs[0].episodes[:length]
            for row, (values, name) in enumerate((([r.returns for r in runs], "greedy return"),
                                                  ([r.success for r in runs], "greedy success"))):
                w = effective_window(5, length)
                curves = np.stack([moving_average(np.asarray(v[:length]), w) for v in values])
                mean = curves.mean(0)
                std = curves.std(0, ddof=1) if len(runs) > 1 else np.zeros(length)
                ax = axes[row, col]
                ax.plot(episodes, mean, lw=1.4, color=colours(k % 10), label=f"{label} ({len(runs)})")
                ax.fill_between(episodes, mean - std, mean + std, color=colours(k % 10), alpha=0.15, lw=0)
                ax.set_ylabel(name)
                ax.grid(alpha=0.3)
        axes[0, col].set_title(scenario, fontsize=9)
        axes[1, col].set_xlabel("training episodes")
        axes[0, col].legend(fontsize=6, title="group (seeds)", title_fontsize=6)
    fig.suptitle("mean ± std over seeds, each seed smoothed over 5 evaluations", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def compare_runs(paths: Iterable, out, by: Sequence[str] | None = None, baseline: str | None = None,
                 reps: int = 2000) -> tuple[RunGroups, list[Path]]:
    """Group the runs under ``paths`` (:func:`group_runs`) and write the comparison into ``out`` (created):
    ``comparison.md``, ``curves.png``, ``results.json`` (marl-eval) and ``runs.csv``. Returns the groups and
    the paths written."""
    from .marl_eval import MarlEvalWarning, write_marl_eval

    groups = group_runs(paths, by, baseline)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = [out / "comparison.md"]
    written[0].write_text(comparison_markdown(groups, reps))
    written.append(_plot(groups, out / "curves.png"))
    with warnings.catch_warnings(record=True) as left_out:
        warnings.simplefilter("always", MarlEvalWarning)
        written.append(write_marl_eval(groups.runs, out / "results.json", per_task=True))
    for w in left_out:
        if issubclass(w.category, MarlEvalWarning):
            print(f"damac-compare: results.json: {w.message}", file=sys.stderr)
    with (out / "runs.csv").open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["run", "group", "scenario", "seed", "finished"])
        for run in groups.runs:
            writer.writerow([run.path, run.method, run.scenario, run.seed, run.finished])
    written.append(out / "runs.csv")
    return groups, written


def main(argv=None) -> None:
    """``damac-compare DIR... [--out DIR] [--by KEY ...] [--baseline LABEL] [--reps N]``."""
    parser = argparse.ArgumentParser(
        prog="damac-compare", description="Tables, curves, statistics and a marl-eval file for any set of "
        "damac-train runs, grouped by the config keys that differ between them.")
    parser.add_argument("paths", nargs="+", metavar="DIR",
                        help="run directories, or folders holding them (a multirun's directory)")
    parser.add_argument("--out", default="comparison", help="where the files go (default: ./comparison)")
    parser.add_argument("--by", nargs="+", metavar="KEY",
                        help="group by these config keys (e.g. algo.beta algo.tau) instead of every key "
                             "that differs")
    parser.add_argument("--baseline", metavar="LABEL", help="the group the others are compared with, as "
                        "comparison.md labels it (default: the first group)")
    parser.add_argument("--reps", type=int, default=2000, help="bootstrap resamples (default 2000)")
    args = parser.parse_args(argv)
    if args.reps < 1:
        parser.exit(2, f"damac-compare: --reps={args.reps} is not allowed: it must be a positive integer\n")
    try:
        groups, written = compare_runs(args.paths, args.out, args.by, args.baseline, args.reps)
    except (ValueError, FileNotFoundError) as error:
        parser.exit(2, f"damac-compare: {error}\n")
    print(f"damac-compare: {len(groups.runs)} runs in {len(groups.groups)} groups "
          f"({', '.join(groups.keys) or 'one group'}); wrote " + ", ".join(str(p) for p in written))


if __name__ == "__main__":
    main()
