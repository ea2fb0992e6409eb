"""The paper's Tables I-III from runs, beside the paper's own numbers (section V-B).

Per cell (a method, or a beta, on one scenario), over its seeds' greedy-evaluation curves
(:mod:`torchrl_damac.analysis.metrics`):

* **the paper's metrics**, read off the curve averaged over the seeds (each seed smoothed by a trailing
  moving average over ``window`` evaluations, clipped to the evaluations after the untrained one; the seeds
  cut to the evaluations they all have): *highest reward* = the averaged curve's maximum, ``± std`` the
  standard deviation over seeds at that evaluation (the tables' reading of the paper's "± std"; the other,
  per-seed maxima, is the score of the statistics below); *episodes to 95%* (Tables I, II) = the first
  evaluation at which the averaged curve reaches ``0.95 x highest``; Table III's *episodes to 90% of h_rew*
  the same with ``0.9 x h_rew``, ``h_rew`` the highest reward over all betas of that DAMAC variant. Both
  are defined only where the maximum is positive ("undefined" otherwise); "not reached by N" where the
  curve never gets there;
* **an absolute threshold** beside them: episodes (and training wall time) until greedy success first
  holds ``>= 0.5`` and ``>= 0.9``, per seed; a seed that never gets there is censored at its last
  evaluation; a cell gives the Kaplan-Meier median and how many seeds got there (``420 (2/3)``), or
  ``> 1000 (1/3)`` where fewer than half did by episode 1000;
* **statistics of the per-seed highest reward** (each seed's own maximum): the cell's IQM where it trims
  (n >= 4) and its mean otherwise, labelled as such, with rliable's bootstrap interval; and for each claim
  "X > Y" (a DAMAC variant at beta = 1 over every other method; Table III: beta = 1 over every other beta)
  the difference of means and ``P(X > Y)`` with their bootstrap intervals, the exact Mann-Whitney and
  permutation p-values and the verdict of :func:`~torchrl_damac.analysis.aggregate.verdict` (at least
  ``min_seeds`` seeds per cell, else only a direction).
"""
from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from typing import Iterable, Sequence

from .metrics import (CellCurve, Threshold, TimeToEvent, episodes_to_fraction_of_max, mean_curve, mean_std,
                      per_run_highest, summarise_times, time_to_success)
from .runs import Run

__all__ = ["PAPER_TABLE1", "PAPER_TABLE2", "PAPER_TABLE3", "SUCCESS_LEVELS", "MethodCell", "summarise_method",
           "format_times", "claims_markdown", "table1_markdown", "table3_markdown"]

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
    "crossing_corridor": {0: (8495, 683, None), 1: (10752, 147, 3280), 2: (10581, 244, 4448),
                          3: (10022, 816, 6536), 4: (8965, 1083, None), 5: (9988, 914, 9184),
                          6: (9327, 718, None)},
    "bottleneck": {0: (2424, 149, 7136), 1: (2529, 205, 2744), 2: (2510, 25, 4424), 3: (2262, 417, None),
                   4: (1914, 358, None), 5: (2087, 444, None), 6: (2460, 25, 3520)},
}
#: the absolute thresholds of greedy success
SUCCESS_LEVELS = (0.5, 0.9)


@dataclass
class MethodCell:
    """One cell: its seeds' averaged curve, per-seed highest rewards and times to greedy success.

    Attributes:
        method: the cell's name; ``seeds`` ``[R]``.
        curve: the seeds' smoothed curves on their common evaluations (:class:`~.metrics.CellCurve`).
        highest: ``[R]`` each seed's own highest reward (the statistics' score).
        success: ``{level: [R] TimeToEvent}`` episodes (and wall time) to greedy success >= level.
    """

    method: str
    seeds: list[int]
    curve: CellCurve
    highest: list[float]
    success: dict[float, list[TimeToEvent]]

    @property
    def last_episode(self) -> float:
        """The last evaluation all seeds have."""
        return float(self.curve.episodes[-1])

    def to_fraction(self, fraction: float = 0.95, reference: float | None = None) -> Threshold:
        """Episodes until the averaged curve reaches ``fraction x reference`` (its own highest when None)."""
        return episodes_to_fraction_of_max(self.curve.episodes, self.curve.mean, fraction, reference)


def summarise_method(runs: Sequence[Run], window: int = 5,
                     levels: Sequence[float] = SUCCESS_LEVELS) -> MethodCell:
    """The cell of ``runs`` (the seeds of one method on one scenario, sharing one evaluation schedule)."""
    runs = sorted(runs, key=lambda r: r.seed)
    curve = mean_curve([r.episodes for r in runs], [r.returns for r in runs], window)
    success = {level: [time_to_success(r.episodes, r.success, level, r.wall_time) for r in runs]
               for level in levels}
    return MethodCell(runs[0].method, [r.seed for r in runs], curve,
                      per_run_highest([r.returns for r in runs], window), success)


def format_times(events: Sequence[TimeToEvent], wall: bool = False) -> str:
    """``median (reached/seeds)`` (Kaplan-Meier; ``> budget`` where it lies beyond) of episodes, or of wall
    time in minutes (``wall``; ``-`` where a run has none)."""
    censored = [e.censored for e in events]
    if wall:
        if any(e.wall_time is None for e in events):
            return "-"
        return summarise_times([e.wall_time for e in events], censored).format(" min", 60.0)
    return str(summarise_times([e.episodes for e in events], censored))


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


def _p(value: float | None) -> str:
    return "-" if value is None else f"{value:.3f}"


def _row(*cells) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def _rule(n: int) -> str:
    return "|" + "---|" * n


_CLAIMS_NOTE = (
    "Intervals: rliable's percentile bootstrap ({reps} resamples of each cell's seeds); with under 5 seeds "
    "per cell about the data's range and anti-conservative (3 vs 3 separated: P(X > Y) [1.00, 1.00], exact "
    "p 0.10). p: two-sided. Verdict: \"holds\" where the Mann-Whitney p < 0.05 in the claimed direction, "
    "\"does not hold\" where p < 0.05 in the opposite one, else \"undecided\"; with fewer than {min_seeds} "
    "seeds in a cell, a direction only (\"the data\": the sign of the difference).")


def claims_markdown(pairs: Sequence[tuple[str, MethodCell, str, MethodCell]], reps: int = 2000,
                    min_seeds: int = 5) -> list[str]:
    """Markdown lines of a table of claims ``X > Y`` on the per-seed highest reward.

    Args:
        pairs: ``[(X's label, X's cell, Y's label, Y's cell)]``.
        reps: bootstrap resamples of the intervals; ``min_seeds``: seeds per cell for a verdict.
    """
    from .aggregate import compare, verdict

    lines = [_row("claim (per-seed highest reward)", "seeds", "difference of means [95% CI]",
                  "P(X > Y) [95% CI]", "p (Mann-Whitney, exact)", "p (permutation)", "the data", "verdict"),
             _rule(8)]
    for x_label, x, y_label, y in pairs:
        c = compare(x.highest, y.highest, reps=reps)
        v = verdict(c, min_n=min_seeds)
        lines.append(_row(f"{x_label} > {y_label}", f"{c.n_x} vs {c.n_y}",
                          f"{c.difference:.0f} [{c.difference_low:.0f}, {c.difference_high:.0f}]",
                          f"{c.probability:.2f} [{c.probability_low:.2f}, {c.probability_high:.2f}]",
                          _p(c.p_mann_whitney), _p(c.p_permutation), f"X {v.direction} Y", v))
    return lines + ["", _CLAIMS_NOTE.format(reps=reps, min_seeds=min_seeds), ""]


def _windows(cells: Iterable[MethodCell]) -> str:
    return " or ".join(map(str, sorted({c.curve.window for c in cells})))


def _paper_cells(paper: dict, scenario: str, method: str) -> tuple[str, str]:
    p = paper.get(scenario, {}).get(method)
    if p is None:
        return "-", "-"
    return _fmt_mean_std(p[0], p[1]), "-" if p[2] is None else f"{p[2]}"


_SUCCESS_NOTE = (
    "Greedy success: the share of agents at their goal at the end of the evaluation episodes. Kaplan-Meier "
    "median over seeds (seeds that got there / seeds); a seed that never gets there is censored at its last "
    "evaluation; \"> N\": fewer than half of the seeds got there by N. Wall time: the run's training wall "
    "time (train.csv), comparable only between runs on one machine.")


def table1_markdown(runs: Sequence[Run], title: str, paper: dict, method_order: Sequence[str],
                    window: int = 5, reps: int = 2000, min_seeds: int = 5) -> str:
    """Table I (or II): per scenario, the paper's metrics beside the paper's numbers, the times to greedy
    success, and the statistics of the per-seed highest rewards with the claims of every DAMAC variant at
    beta = 1 over every other method (see the module docstring).

    Args:
        runs: the runs of the table (any scenarios; a cell is a method's seeds on one scenario).
        title: the heading; ``paper``: ``{scenario: {method: (highest, std, episodes to 95% or None)}}``.
        method_order: the rows' order (others follow, sorted).
        window: the nominal smoothing window; ``reps``: bootstrap resamples; ``min_seeds``: for verdicts.
    """
    from .aggregate import central_interval

    lines = [f"# {title}", ""]
    for scenario, scenario_runs in sorted(_group(runs, lambda r: r.scenario).items()):
        by_method = _group(scenario_runs, lambda r: r.method)
        cells = {m: summarise_method(by_method[m], window) for m in _order(by_method, method_order)}
        unfinished = [r for r in scenario_runs if not r.finished]
        warning = (f" **{len(unfinished)} of {len(scenario_runs)} runs are unfinished** and enter as they "
                   f"stand ({', '.join(sorted({r.method for r in unfinished}))})." if unfinished else "")
        episodes = min(c.last_episode for c in cells.values())
        intro = ("Greedy evaluation return (sum over agents and steps). Each seed's curve is smoothed by "
                 f"a trailing moving average over {_windows(cells.values())} evaluations (the nominal "
                 f"{window}, clipped to the evaluations after the untrained one), then averaged over the "
                 "cell's seeds on the evaluations they all have (every cell to episode "
                 f"{episodes:.0f} or later).{warning}")
        lines += [f"## {scenario}", "", intro, "",
                  "### The paper's metrics", "",
                  _row("method", "seeds", "highest reward (max of the mean curve ± std over seeds there)",
                       "episodes to 95% of it", "paper: highest reward", "paper: episodes to 95%"), _rule(6)]
        for method, cell in cells.items():
            highest, std, _ = cell.curve.highest
            lines.append(_row(method, len(cell.seeds), _fmt_mean_std(highest, std), cell.to_fraction(0.95),
                              *_paper_cells(paper, scenario, method)))
        lines += ["", "Episodes to 95%: the first evaluation at which the averaged curve reaches 0.95 x "
                  "its maximum; undefined where the maximum is <= 0 (0.95 x a negative number lies above "
                  "it).", "",
                  "### An absolute threshold: greedy success", "",
                  _row("method", "seeds", *[f"{what} to success >= {lv:g}" for lv in SUCCESS_LEVELS
                                            for what in ("episodes", "wall time")]),
                  _rule(2 + 2 * len(SUCCESS_LEVELS))]
        for method, cell in cells.items():
            lines.append(_row(method, len(cell.seeds), *[format_times(cell.success[lv], wall)
                                                         for lv in SUCCESS_LEVELS for wall in (False, True)]))
        lines += ["", _SUCCESS_NOTE, "", "### Per-seed highest reward and the claims", "",
                  _row("method", "seeds", "per-seed highest reward (mean ± std)",
                       "IQM (4+ seeds) or mean [95% CI]"),
                  _rule(4)]
        central = central_interval({m: c.highest for m, c in cells.items()}, reps=reps)
        for method, cell in cells.items():
            lines.append(_row(method, len(cell.seeds), _fmt_mean_std(*mean_std(cell.highest)),
                              central[method].format()))
        lines += ["", "Per-seed highest reward: each seed's own maximum of its smoothed curve. IQM trims "
                  "a quarter of the seeds on each side, so only from 4 seeds on; below, the cell is the "
                  "mean.", ""]
        # every DAMAC variant at beta = 1 (the paper's, and the one with the entropy bonus) against every
        # other method; a pair of variants once
        at_1 = {r.method for r in scenario_runs if r.algorithm == "damac" and r.beta == 1.0}
        references = [m for m in cells if m in at_1]
        pairs = [(ref, cells[ref], m, cells[m]) for i, ref in enumerate(references) for m in cells
                 if m != ref and m not in references[:i]]
        lines += claims_markdown(pairs, reps, min_seeds) if pairs else []
    return "\n".join(lines)


def table3_markdown(runs: Sequence[Run], title: str, paper: dict, window: int = 5, reps: int = 2000,
                    min_seeds: int = 5) -> str:
    """Table III: per scenario and DAMAC variant, the highest reward of each beta and the episodes to 90% of
    ``h_rew`` (the variant's highest reward over all betas), the times to greedy success, the paper's row
    beside, and the claims of beta = 1 over every other beta.

    Args:
        runs: DAMAC runs of any betas and scenarios; ``paper``: ``{scenario: {beta: (highest, std, episodes
            to 90% or None)}}``; ``window``, ``reps``, ``min_seeds``: as for :func:`table1_markdown`.
    """
    lines = [f"# {title}", ""]
    for scenario, scenario_runs in sorted(_group(runs, lambda r: r.scenario).items()):
        lines += [f"## {scenario}", ""]
        for variant, variant_runs in sorted(_group(scenario_runs, lambda r: r.variant).items()):
            by_beta = _group(variant_runs, lambda r: r.beta)
            betas = sorted(by_beta)
            unfinished = sum(not r.finished for r in variant_runs)
            cells = {b: summarise_method(by_beta[b], window) for b in betas}
            h_rew = max(c.curve.highest[0] for c in cells.values())
            note = (f" ({unfinished} of {len(variant_runs)} runs unfinished, as they stand)" if unfinished
                    else "")
            lines += [f"### {variant}: h_rew = {h_rew:.0f}{note}", "",
                      "| " + _row(*[f"beta = {b:g}" for b in betas]), _rule(1 + len(betas)),
                      _row("seeds", *[len(cells[b].seeds) for b in betas]),
                      _row("highest reward (max of the mean curve ± std)",
                           *[_fmt_mean_std(*cells[b].curve.highest[:2]) for b in betas]),
                      _row("episodes to 90% of h_rew", *[cells[b].to_fraction(0.9, h_rew) for b in betas])]
            for lv in SUCCESS_LEVELS:
                lines.append(_row(f"episodes to success >= {lv:g}",
                                  *[format_times(cells[b].success[lv]) for b in betas]))
            p = paper.get(scenario, {})
            if variant == "DAMAC" and p:
                known = [float(b).is_integer() and int(b) in p for b in betas]
                lines.append(_row("paper: highest reward", *[_fmt_mean_std(*p[int(b)][:2]) if k else "-"
                                                             for b, k in zip(betas, known)]))
                lines.append(_row("paper: episodes to 90%", *[
                    ("Not achieved" if p[int(b)][2] is None else p[int(b)][2]) if k else "-"
                    for b, k in zip(betas, known)]))
            lines.append("")
            if 1.0 in cells and len(cells) > 1:
                lines += claims_markdown([("beta = 1", cells[1.0], f"beta = {b:g}", cells[b])
                                          for b in betas if b != 1.0], reps, min_seeds)
        lines += [f"Smoothing over {window} evaluations, clipped to the evaluations after the untrained one; "
                  "h_rew: the highest reward (max of the mean curve) over all betas; episodes to 90% are "
                  "undefined where h_rew <= 0. Success: Kaplan-Meier median over seeds (reached/seeds), "
                  "censored seeds counted.", ""]
    return "\n".join(lines)
