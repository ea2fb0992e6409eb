"""The paper's Tables I-III from runs, beside the paper's own numbers (section V-B).

Per run (a seed), over its greedy-evaluation curve (:mod:`torchrl_damac.analysis.metrics`):

* *highest reward*: the maximum of the curve smoothed over ``window`` evaluations; a method's cell is
  mean ± std (ddof = 1) over seeds;
* *episodes to 95%* (Tables I, II): the first evaluation from which the smoothed curve holds
  ``R0 + 0.95 (R_max - R0)`` for ``hold`` evaluations, with ``R_max`` the run's own highest reward;
* *episodes to 90% of h_rew* (Table III): the same with ``0.9`` and ``R_max = h_rew``, the highest
  mean-over-seeds reward of all betas of that DAMAC variant on that scenario, as the paper defines it.

A run that never holds the threshold is *censored*; a cell gives the median over the seeds that got
there and how many did (``3168 (5/6)``), or ``not reached (0/6)``.

Below Tables I and II, rliable's aggregate statistics per scenario: the interquartile mean of the
highest rewards with its stratified-bootstrap 95% interval, and the probability that a DAMAC run
beats a run of each other method.
"""
from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from .metrics import episodes_to_fraction, highest_reward, mean_std
from .runs import Run

__all__ = ["PAPER_TABLE1", "PAPER_TABLE2", "PAPER_TABLE3", "MethodCell", "summarise_method", "table1_markdown",
           "table3_markdown", "format_episodes"]

# (highest reward mean, std, episodes to 95%) as printed in the paper; None where it gives none
PAPER_TABLE1 = {
    "crossing_corridor": {"DAMAC": (10752, 147, 3760), "DAMAC (beta=0)": (8495, 683, None),
                          "MAAC": (9296, 666, 6608), "COMA": (6178, 860, 9408), "MADDPG": (8072, 758, 9288)},
    "bottleneck": {"DAMAC": (2529, 20, 3168), "DAMAC (beta=0)": (2424, 149, None),
                   "MAAC": (2518, 53, 6536), "COMA": (2051, 658, 8280), "MADDPG": (1612, 358, 9272)},
}
PAPER_TABLE2 = {"crossing_corridor": {"DAMAC": (13797, 93, 3512), "MAAC": (13218, 868, 5520),
                                      "COMA": (10528, 2297, 8528), "MADDPG": (9209, 242, 8464)}}
# beta -> (highest mean, std, episodes to 90% of h_rew or None for "Not achieved")
PAPER_TABLE3 = {
    "crossing_corridor": {0: (8495, 683, None), 1: (10752, 147, 3280), 2: (10581, 244, 4448), 3: (10022, 816, 6536),
                          4: (8965, 1083, None), 5: (9988, 914, 9184), 6: (9327, 718, None)},
    "bottleneck": {0: (2424, 149, 7136), 1: (2529, 205, 2744), 2: (2510, 25, 4424), 3: (2262, 417, None),
                   4: (1914, 358, None), 5: (2087, 444, None), 6: (2460, 25, 3520)},
}


@dataclass
class MethodCell:
    """One method on one scenario: per-seed highest rewards and episodes to the threshold."""

    method: str
    seeds: list[int]
    highest: list[float]
    episodes_to: list[float | None]
    last_episode: float

    @property
    def highest_mean_std(self) -> tuple[float, float]:
        return mean_std(self.highest)


def summarise_method(runs: Sequence[Run], fraction: float = 0.95, r_max: float | None = None,
                     window: int = 5, hold: int = 3) -> MethodCell:
    """The cell of one method: each seed's highest reward and episodes to ``fraction`` of ``r_max``
    (each run's own highest reward when ``r_max`` is None)."""
    highest = [highest_reward(r.returns, window) for r in runs]
    episodes_to = [episodes_to_fraction(r.episodes, r.returns, fraction, best if r_max is None else r_max,
                                        window, hold) for r, best in zip(runs, highest)]
    return MethodCell(runs[0].method, [r.seed for r in runs], highest, episodes_to,
                      float(min(r.episodes[-1] for r in runs)))


def format_episodes(values: Sequence[float | None]) -> str:
    """``median (reached/total)`` over the seeds that reached the threshold; censored seeds are counted."""
    reached = [v for v in values if v is not None]
    if not reached:
        return f"not reached (0/{len(values)})"
    return f"{np.median(reached):.0f} ({len(reached)}/{len(values)})"


def _fmt_mean_std(mean: float, std: float) -> str:
    return f"{mean:.0f} ± {std:.0f}"


def _group(runs: Iterable[Run], key) -> dict:
    groups = defaultdict(list)
    for run in runs:
        groups[key(run)].append(run)
    return {k: sorted(v, key=lambda r: r.seed) for k, v in groups.items()}


def _order(methods: Iterable[str], preferred: Sequence[str]) -> list[str]:
    methods = list(methods)
    return [m for m in preferred if m in methods] + sorted(m for m in methods if m not in preferred)


def table1_markdown(runs: Sequence[Run], title: str, paper: dict, method_order: Sequence[str],
                    window: int = 5, hold: int = 3, reps: int = 2000) -> str:
    """Table I (or II): per scenario, each method's highest reward and episodes to 95%, the paper's
    numbers beside them, then rliable's IQM intervals and probabilities of improvement."""
    from .aggregate import iqm_interval, probability_of_improvement

    lines = [f"# {title}", ""]
    for scenario, scenario_runs in sorted(_group(runs, lambda r: r.scenario).items()):
        by_method = _group(scenario_runs, lambda r: r.method)
        cells = {m: summarise_method(by_method[m], 0.95, None, window, hold)
                 for m in _order(by_method, method_order)}
        episodes = min(c.last_episode for c in cells.values())
        unfinished = [r for r in scenario_runs if not r.finished]
        warning = (f" **{len(unfinished)} of {len(scenario_runs)} runs are unfinished** and enter as they stand "
                   f"({', '.join(sorted({r.method for r in unfinished}))})." if unfinished else "")
        lines += [f"## {scenario}", "",
                  f"Greedy evaluation return (sum over agents and steps), smoothed over {window} evaluations; "
                  f"runs of {episodes:.0f} episodes or more.{warning}", "",
                  "| method | seeds | highest reward (mean ± std) | episodes to 95% (median, reached/seeds) "
                  "| paper: highest reward | paper: episodes to 95% |", "|---|---|---|---|---|---|"]
        for method, cell in cells.items():
            p = paper.get(scenario, {}).get(method)
            paper_cells = ("-", "-") if p is None else (
                _fmt_mean_std(p[0], p[1]), "-" if p[2] is None else f"{p[2]}")
            lines.append(f"| {method} | {len(cell.seeds)} | {_fmt_mean_std(*cell.highest_mean_std)} | "
                         f"{format_episodes(cell.episodes_to)} | {paper_cells[0]} | {paper_cells[1]} |")
        # every DAMAC variant at beta = 1 (the paper's, and the one with the entropy bonus) is measured
        # against every other method: both appear wherever they differ
        damac_at_1 = {r.method for r in scenario_runs if r.algorithm == "damac" and r.beta == 1.0}
        references = [m for m in cells if m in damac_at_1] or ["DAMAC"]
        lines += ["", f"rliable (stratified bootstrap, {reps} resamples, 95% intervals; with this few seeds "
                  "the intervals are wide):", "",
                  "| method | IQM of highest reward [95% CI] | "
                  + " | ".join(f"P({ref} run > this method's run) [95% CI]" for ref in references) + " |",
                  "|---|---|" + "---|" * len(references)]
        iqm = iqm_interval({m: np.array(c.highest) for m, c in cells.items()}, reps=reps)
        for method, cell in cells.items():
            pois = []
            for ref in references:
                if ref not in cells or method == ref:
                    pois.append("-")
                    continue
                p, lo, hi = probability_of_improvement(np.array(cells[ref].highest), np.array(cell.highest), reps=reps)
                pois.append(f"{p:.2f} [{lo:.2f}, {hi:.2f}]")
            lines.append(f"| {method} | {iqm[method][0]:.0f} [{iqm[method][1]:.0f}, {iqm[method][2]:.0f}] | "
                         + " | ".join(pois) + " |")
        lines.append("")
    return "\n".join(lines)


def table3_markdown(runs: Sequence[Run], title: str, paper: dict, window: int = 5, hold: int = 3) -> str:
    """Table III: per scenario and DAMAC variant, the highest reward for each beta and the episodes to
    90% of ``h_rew`` (the variant's best mean highest reward over all betas), the paper's row beside."""
    lines = [f"# {title}", ""]
    for scenario, scenario_runs in sorted(_group(runs, lambda r: r.scenario).items()):
        lines += [f"## {scenario}", ""]
        for variant, variant_runs in sorted(_group(scenario_runs, lambda r: r.variant).items()):
            by_beta = _group(variant_runs, lambda r: r.beta)
            betas = sorted(by_beta)
            unfinished = sum(not r.finished for r in variant_runs)
            highest = {b: summarise_method(by_beta[b], window=window, hold=hold) for b in betas}
            h_rew = max(c.highest_mean_std[0] for c in highest.values())
            cells = {b: summarise_method(by_beta[b], 0.9, h_rew, window, hold) for b in betas}
            header = " | ".join(f"beta = {b:g}" for b in betas)
            note = f" ({unfinished} of {len(variant_runs)} runs unfinished, as they stand)" if unfinished else ""
            lines += [f"### {variant}: h_rew = {h_rew:.0f}{note}", "", f"| | {header} |", "|---|" + "---|" * len(betas)]
            lines.append("| seeds | " + " | ".join(str(len(cells[b].seeds)) for b in betas) + " |")
            lines.append("| highest reward | " + " | ".join(_fmt_mean_std(*cells[b].highest_mean_std) for b in betas) + " |")
            lines.append("| episodes to 90% of h_rew | " + " | ".join(format_episodes(cells[b].episodes_to)
                                                                     for b in betas) + " |")
            p = paper.get(scenario, {})
            if variant == "DAMAC" and p:
                lines.append("| paper: highest reward | " + " | ".join(
                    _fmt_mean_std(*p[int(b)][:2]) if float(b).is_integer() and int(b) in p else "-" for b in betas) + " |")
                lines.append("| paper: episodes to 90% | " + " | ".join(
                    ("Not achieved" if p[int(b)][2] is None else str(p[int(b)][2]))
                    if float(b).is_integer() and int(b) in p else "-" for b in betas) + " |")
            lines.append("")
    return "\n".join(lines)
