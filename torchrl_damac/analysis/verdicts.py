"""The verdict table: each claim of the paper (Saeed, Cullen, Erfani, Alpcan, IJCNN 2021), on each
scenario and schedule, decided from per-seed scores of greedy evaluation.

The claims (section V-B, Tables I and III), as :func:`paper_claims` lists them:

* **DAMAC over the baselines** (Table I): DAMAC at beta = 1 (the paper's, and our variant with the entropy
  bonus) against MAAC, COMA and MADDPG (and MAPPO, ours), in highest reward and in episodes;
* **beta = 1 over beta = 0** (Tables I, III; the lambda headline, 10 seeds per cell);
* **Table III's trend in beta**: beta = 1 over each other beta > 0 that the runs hold;
* **lambda helps other algorithms** (section VI: the approach "can be used with other MARL algorithms"):
  X with lambda (beta = 1) over X at beta = 0, for every baseline.

Each claim is decided on three per-seed scores (:data:`METRICS`): the highest greedy return (the run's own
maximum of its smoothed evaluation curve, as in the tables' statistics), the episodes until greedy success
first holds >= 0.5 (fewer is better; a run that never got there is censored at its budget, and since a
cell's runs share one budget the censored ones tie at the worst rank: the Mann-Whitney test is then
Gehan's test for censored data at a common censoring time), and the final greedy success (the mean of the
last three evaluations). :func:`~torchrl_damac.analysis.aggregate.compare` gives the effect, its 95%
bootstrap interval, ``P(X better)`` and the exact p-values; :func:`~torchrl_damac.analysis.aggregate.verdict`
says "holds", "does not hold" (the opposite is significant) or "undecided" (with fewer than the claim's
seeds per cell: a direction only).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterable, Mapping, Sequence

import numpy as np

from .metrics import smooth, summarise_times, time_to_success
from .runs import Run

__all__ = ["Metric", "METRICS", "Claim", "ClaimResult", "paper_claims", "decide", "verdict_markdown",
           "verdict_summary_markdown"]

BASELINE_TITLES = ("MAAC", "COMA", "MADDPG", "MAPPO")
#: the DAMAC variants at beta = 1 whose claims are tested, and their beta = 0 twins
DAMAC_VARIANTS = {"DAMAC": "DAMAC (beta=0)", "DAMAC (entropy 0.01)": "DAMAC (beta=0, entropy 0.01)"}


@dataclass(frozen=True)
class Metric:
    """A per-seed score.

    Attributes:
        name: how the table names it.
        score: ``Run -> float``, higher is better (a lower-is-better quantity enters negated).
        show: formats a cell (its runs) for the table.
        lower_is_better: the quantity is negated in ``score``; the table shows it un-negated.
    """

    name: str
    score: Callable[[Run], float]
    show: Callable[[Sequence[Run]], str]
    lower_is_better: bool = False


def _highest(run: Run) -> float:
    return float(np.max(smooth(run.returns, 5)))


def _episodes_to_half(run: Run) -> float:
    """Episodes to greedy success >= 0.5; a censored run at its last evaluation + 1 (after every run that
    got there by then), negated (higher is better)."""
    event = time_to_success(run.episodes, run.success, 0.5)
    return -(event.episodes + 1.0 if event.censored else event.episodes)


def _final_success(run: Run) -> float:
    return float(np.mean(run.success[-3:]))


def _show_mean(score: Callable[[Run], float], digits: int | None) -> Callable[[Sequence[Run]], str]:
    """The cell's mean with ``digits`` decimals (``None``: :func:`~.aggregate.display_digits` of the
    scores)."""
    def show(runs: Sequence[Run]) -> str:
        from .aggregate import display_digits

        values = np.array([score(r) for r in runs])
        shown = display_digits(values) if digits is None else digits
        return f"{values.mean():.{shown}f}"
    return show


def _show_survival(runs: Sequence[Run]) -> str:
    events = [time_to_success(r.episodes, r.success, 0.5) for r in runs]
    return str(summarise_times([e.episodes for e in events], [e.censored for e in events]))


METRICS = (
    Metric("highest greedy return", _highest, _show_mean(_highest, None)),
    Metric("episodes to greedy success >= 0.5", _episodes_to_half, _show_survival, lower_is_better=True),
    Metric("final greedy success", _final_success, _show_mean(_final_success, 2)),
)


@dataclass(frozen=True)
class Claim:
    """"X is better than Y" on one scenario and schedule.

    Attributes:
        family: the paper's claim it belongs to (e.g. ``"DAMAC over the baselines"``).
        x, y: the cells' method labels (:func:`~torchrl_damac.analysis.runs.method_label`).
        min_seeds: seeds per cell for a verdict (5; 10 for the lambda headline).
    """

    family: str
    x: str
    y: str
    min_seeds: int = 5


@dataclass(frozen=True)
class ClaimResult:
    """One claim on one metric: the cells, the comparison and the verdict."""

    scenario: str
    schedule: str
    claim: Claim
    metric: Metric
    x_runs: tuple
    y_runs: tuple
    comparison: object  # aggregate.Comparison
    verdict: object  # aggregate.Verdict

    @property
    def budget(self) -> float:
        """The last evaluation every run of both cells has."""
        return float(min(r.episodes[-1] for r in self.x_runs + self.y_runs))


def paper_claims(methods: Iterable[str], headline_seeds: int = 10) -> list[Claim]:
    """The claims the cells ``methods`` (labels present on one scenario and schedule) can test."""
    methods = set(methods)
    claims = []
    for damac, damac_beta0 in DAMAC_VARIANTS.items():
        if damac not in methods:
            continue
        claims += [Claim("DAMAC over the baselines", damac, b) for b in BASELINE_TITLES if b in methods]
        if damac_beta0 in methods:
            claims.append(Claim("beta = 1 over beta = 0", damac, damac_beta0, headline_seeds))
        others = sorted((m for m in methods
                         if _beta_of(m) not in (None, 0.0, 1.0) and _same_variant(damac, m)),
                        key=_beta_of)
        claims += [Claim("Table III: beta = 1 over other betas", damac, m) for m in others]
    for title in BASELINE_TITLES:
        with_lambda = f"{title} (+lambda, beta=1)"
        if title in methods and with_lambda in methods:
            claims.append(Claim("lambda helps other algorithms", with_lambda, title))
    return claims


def _beta_of(label: str) -> float | None:
    """The beta of a DAMAC label ``DAMAC (beta=3)`` / ``DAMAC (beta=3, entropy 0.01)``; None otherwise."""
    if not label.startswith("DAMAC (beta="):
        return None
    return float(label[len("DAMAC (beta="):].split(",")[0].rstrip(")"))


def _same_variant(damac: str, other: str) -> bool:
    return ("entropy" in damac) == ("entropy" in other)


def decide(schedules: Mapping[str, Sequence[Run]], metrics: Sequence[Metric] = METRICS, reps: int = 2000,
           headline_seeds: int = 10,
           claims: Callable[[Iterable[str]], list[Claim]] | None = None) -> list[ClaimResult]:
    """Every claim of :func:`paper_claims` (or of ``claims``) on every scenario of every schedule, on every
    metric.

    Args:
        schedules: ``{schedule name: runs}`` (e.g. ``{"paper preset": ..., "tuned": ...}``).
        metrics: the per-seed scores; ``reps``: bootstrap resamples; ``headline_seeds``: seeds per cell
            for beta = 1 over beta = 0.
        claims: the cells' labels on one scenario and schedule -> the claims to test among them; None:
            the paper's (:func:`paper_claims`).
    """
    from .aggregate import compare, verdict

    if claims is None:
        claims = lambda methods: paper_claims(methods, headline_seeds)  # noqa: E731

    results = []
    for schedule, runs in schedules.items():
        by_cell: dict[tuple[str, str], list[Run]] = {}
        for run in runs:
            by_cell.setdefault((run.scenario, run.method), []).append(run)
        for scenario in sorted({s for s, _ in by_cell}):
            cells = {m: sorted(rs, key=lambda r: r.seed) for (s, m), rs in by_cell.items() if s == scenario}
            for claim in claims(cells):
                x_runs, y_runs = tuple(cells[claim.x]), tuple(cells[claim.y])
                for metric in metrics:
                    c = compare([metric.score(r) for r in x_runs], [metric.score(r) for r in y_runs],
                                reps=reps)
                    results.append(ClaimResult(scenario, schedule, claim, metric, x_runs, y_runs, c,
                                               verdict(c, min_n=claim.min_seeds)))
    return results


def _effect(result: ClaimResult) -> str:
    c = result.comparison
    sign = -1.0 if result.metric.lower_is_better else 1.0  # back to the quantity's own sign: X - Y
    low, high = sorted((sign * c.difference_low + 0.0, sign * c.difference_high + 0.0))  # + 0.0: no "-0"
    if result.metric.lower_is_better:  # episodes
        digits = 0
    elif "success" in result.metric.name:
        digits = 2
    else:  # returns: whole numbers in the hundreds, decimals on a task whose returns are a few units
        from .aggregate import display_digits

        digits = display_digits([c.difference, low, high])
    return f"{sign * c.difference + 0.0:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def _p(value: float) -> str:
    """A p-value to 3 decimals; one that rounds to 0.000 is ``< 0.001``."""
    return "< 0.001" if value < 0.0005 else f"{value:.3f}"


def _row(*cells) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


_NOTE = (
    "Per-seed scores from greedy evaluation. *highest greedy return*: the seed's maximum of its evaluation "
    "curve smoothed over 5 evaluations (clipped to the run); *episodes to greedy success >= 0.5*: the "
    "first evaluation at that success, a seed that never got there censored at its budget (cells: the "
    "Kaplan-Meier median and seeds that got there; the effect is a difference of means with censored "
    "seeds at their budget, so a bound); *final greedy success*: the mean of the last 3 evaluations. "
    "Cells are means (no IQM: it trims nothing below 4 seeds and the tests compare all seeds). Effect: X - "
    "Y with rliable's 95% percentile bootstrap interval; P(X better): rliable's probability of improvement "
    "with its interval; p: two-sided, exact Mann-Whitney (ties: its exact permutation distribution) and "
    "exact permutation of the difference of means (a second look). **holds**: Mann-Whitney p < 0.05 in the "
    "claimed direction with at least the claim's seeds per cell (5; 10 for beta = 1 over beta = 0); **does "
    "not hold**: Mann-Whitney p < 0.05 in the opposite direction; **undecided** otherwise (fewer seeds: a "
    "direction only, `>` or `<` X against Y in the claimed sense).")


def verdict_markdown(results: Sequence[ClaimResult], title: str = "Verdicts") -> str:
    """The verdict table (one row per claim and metric), grouped by scenario and schedule."""
    lines = [f"# {title}", "", _NOTE, ""]
    groups: dict[tuple[str, str], list[ClaimResult]] = {}
    for r in results:
        groups.setdefault((r.scenario, r.schedule), []).append(r)
    for (scenario, schedule), rows in groups.items():
        budgets = sorted({r.budget for r in rows})
        budget = f"{budgets[0]:.0f}" if len(budgets) == 1 else f"{budgets[0]:.0f} to {budgets[-1]:.0f}"
        lines += [f"## {scenario}, {schedule}", "", f"Budget: {budget} episodes (the last evaluation of both "
                  "cells).", "",
                  _row("claim", "X", "Y", "metric", "seeds", "X", "Y", "effect X - Y [95% CI]",
                       "P(X better) [95% CI]", "p (Mann-Whitney)", "p (permutation)", "verdict"),
                  "|" + "---|" * 12]
        for r in rows:
            c, v = r.comparison, r.verdict
            better = {">": "X better", "<": "X worse", "=": "tie"}[v.direction]
            status = v.status if v.status != "undecided" else f"undecided ({better})"
            lines.append(_row(r.claim.family, r.claim.x, r.claim.y, r.metric.name, f"{c.n_x} vs {c.n_y}",
                              r.metric.show(r.x_runs), r.metric.show(r.y_runs), _effect(r),
                              f"{c.probability:.2f} [{c.probability_low:.2f}, {c.probability_high:.2f}]",
                              _p(c.p_mann_whitney), "-" if c.p_permutation is None else _p(c.p_permutation),
                              status))
        lines.append("")
    return "\n".join(lines)


def _status(result: ClaimResult) -> str:
    """The verdict in bold where it decides, else "undecided" with the side the cells lean to."""
    v = result.verdict
    if v.status != "undecided":
        return f"**{v.status}**"
    return "undecided" + {">": " (better)", "<": " (worse)", "=": ""}[v.direction]


def verdict_summary_markdown(results: Sequence[ClaimResult], title: str = "The verdict table") -> str:
    """The verdict table at a glance: one row per claim (scenario, schedule, X against Y), one column per
    metric with its verdict, effect X - Y [95% CI] and exact Mann-Whitney p (the rows of
    :func:`verdict_markdown`, folded)."""
    metrics: list[str] = []
    claims: dict[tuple, dict[str, ClaimResult]] = {}
    for r in results:
        if r.metric.name not in metrics:
            metrics.append(r.metric.name)
        claims.setdefault((r.scenario, r.schedule, r.claim), {})[r.metric.name] = r
    lines = [f"# {title}", "",
             "One row per claim; each metric's cell: verdict, effect X - Y [95% CI], exact Mann-Whitney p "
             "(the rules, the cells' values and P(X better) are in verdicts.md). Budget: the last evaluation "
             "of both cells, in episodes.", "",
             _row("scenario", "schedule", "claim", "X", "Y", "seeds", "budget", *metrics),
             "|" + "---|" * (7 + len(metrics))]
    for (scenario, schedule, claim), by_metric in claims.items():
        first = next(iter(by_metric.values()))
        cells = []
        for name in metrics:
            r = by_metric.get(name)
            cells.append("" if r is None else
                         f"{_status(r)}: {_effect(r)}, p {_p(r.comparison.p_mann_whitney)}")
        lines.append(_row(scenario, schedule, claim.family, claim.x, claim.y,
                          f"{first.comparison.n_x} vs {first.comparison.n_y}", f"{first.budget:.0f}", *cells))
    lines.append("")
    return "\n".join(lines)
