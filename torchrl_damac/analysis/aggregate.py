"""Statistics over runs that mean what they say: rliable (Agarwal et al., NeurIPS 2021) for the point
estimates and bootstrap intervals, scipy for exact p-values.

Scores are per-run values of one cell (a method on a scenario): arrays ``[runs]`` (or ``[runs, tasks]``
where rliable takes several tasks). A *comparison* of two cells (:func:`compare`) gives:

* the effect: the difference of means ``mean(x) - mean(y)`` and rliable's probability of improvement
  ``P(X > Y)`` (a run of X beats a run of Y; ties count half);
* 95% intervals of both: rliable's stratified percentile bootstrap, resampling each cell's runs
  independently. **With n < 5 runs per cell these intervals are close to the range of the data and
  anti-conservative** (3 vs 3 complete separation: the probability's interval is [1, 1] while the exact
  p is 0.10): read them beside the p-values;
* p-values, two-sided: the exact Mann-Whitney U (``scipy.stats.mannwhitneyu(method="exact")``; with ties
  the exact permutation distribution of U, ``scipy.stats.PermutationMethod``) and a permutation test of the
  difference of means (``scipy.stats.permutation_test``, exact: every split of the pooled runs, where
  there are at most ``EXACT_LIMIT``; otherwise 9999 seeded resamples).

A cell's central value (:func:`central_interval`) is the interquartile mean only where it trims, n >= 4
(rliable's IQM trims ``int(0.25 n)`` runs per side, nothing below 4); below that it is the plain mean and
labelled ``"mean"``.

:func:`verdict` turns a comparison of a claim "X > Y" (or "X < Y") into "holds", "does not hold" or
"undecided". **"Does not hold" means the opposite is significant**: the Mann-Whitney p < alpha (5%) with
the effect in the opposite direction. A claim with fewer than ``min_n`` runs in either cell (5; 10 for the
lambda headline) is "undecided" whatever its p: only a direction.

``pip install 'torchrl_damac[repro]'`` installs rliable (pandas < 3: rliable needs arch < 8, which
fails to import with pandas 3).
"""
from __future__ import annotations

import math
import warnings
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Mapping

import numpy as np

__all__ = ["EXACT_LIMIT", "Estimate", "central_interval", "display_digits", "probability_of_improvement",
           "Comparison", "compare", "mann_whitney_p", "permutation_p", "Verdict", "verdict",
           "require_rliable"]

#: the most splits of the pooled runs the permutation tests enumerate exactly (10 vs 10: 184,756)
EXACT_LIMIT = 200_000


def display_digits(values, whole_from: float = 20.0) -> int:
    """Decimals to print returns with: 0 where the largest magnitude of ``values`` is at least
    ``whole_from`` (our scenarios' returns, in the hundreds), 2 below it (a VMAS task's, a few units)."""
    values = np.abs(np.asarray(values, dtype=float))
    values = values[np.isfinite(values)]
    return 0 if not values.size or values.max() >= whole_from else 2


def require_rliable():
    """rliable's ``(library, metrics)`` modules, or an ImportError that says how to install them."""
    try:
        from rliable import library, metrics
    except ImportError as err:  # rliable missing, or its arch dependency broken by pandas >= 3
        raise ImportError(
            "the reproduction's statistics need rliable: pip install 'torchrl_damac[repro]' "
            f"(rliable with pandas < 3); the import failed with: {err}"
        ) from err
    return library, metrics


@contextmanager
def _quiet_bootstrap(seed: int):
    """rliable's bootstrap, reproducible and quiet: rliable hands arch a ``RandomState``, which arch >= 7
    deprecates (a FutureWarning per call) and does not draw from alone, the resamples also depend on numpy's
    global generator; so that equal inputs and ``seed`` give equal intervals on every call, that generator
    is seeded with ``seed`` for the call and restored after it."""
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", category=FutureWarning, module=r"arch\..*")
            yield
    finally:
        np.random.set_state(state)


def _as_scores(values) -> np.ndarray:
    scores = np.asarray(values, dtype=np.float64)
    if scores.ndim == 1:
        scores = scores[:, None]
    if scores.ndim != 2 or scores.shape[0] == 0:
        raise ValueError("scores must be [runs] or [runs, tasks] with at least one run, got shape "
                         f"{list(scores.shape)}")
    return scores


@dataclass(frozen=True)
class Estimate:
    """A cell's central value: ``label`` is ``"IQM"`` (n >= 4, where it trims) or ``"mean"``; ``value`` with
    its stratified-bootstrap interval ``[low, high]``; ``n`` runs."""

    label: str
    value: float
    low: float
    high: float
    n: int

    def format(self, digits: int = 0) -> str:
        return f"{self.label} {self.value:.{digits}f} [{self.low:.{digits}f}, {self.high:.{digits}f}]"


def central_interval(scores: Mapping[str, np.ndarray], reps: int = 2000, seed: int = 0,
                     confidence: float = 0.95) -> dict[str, Estimate]:
    """Each cell's interquartile mean (n >= 4) or mean (n < 4), with its stratified-bootstrap interval.

    Args:
        scores: ``{cell: [runs] or [runs, tasks]}``.
        reps: bootstrap resamples; ``seed`` fixes them (the same numbers on every call).
    """
    library, metrics = require_rliable()
    out = {}
    for key, values in scores.items():
        x = _as_scores(values)
        trims = x.shape[0] >= 4
        aggregate = metrics.aggregate_iqm if trims else metrics.aggregate_mean
        with _quiet_bootstrap(seed):
            point, interval = library.get_interval_estimates(
                {key: x}, lambda s, f=aggregate: np.array([f(s)]), reps=reps,
                confidence_interval_size=confidence, random_state=np.random.RandomState(seed))
        out[key] = Estimate("IQM" if trims else "mean", float(point[key][0]), float(interval[key][0, 0]),
                            float(interval[key][1, 0]), int(x.shape[0]))
    return out


def _interval(x: np.ndarray, y: np.ndarray, func, reps: int, seed: int, confidence: float):
    library, _ = require_rliable()
    with _quiet_bootstrap(seed):
        point, interval = library.get_interval_estimates(
            {"x,y": (x, y)}, func, reps=reps, confidence_interval_size=confidence,
            random_state=np.random.RandomState(seed))
    low, high = np.asarray(interval["x,y"], dtype=np.float64).ravel()
    return float(np.asarray(point["x,y"]).ravel()[0]), float(low), float(high)


def probability_of_improvement(x, y, reps: int = 2000, seed: int = 0,
                               confidence: float = 0.95) -> tuple[float, float, float]:
    """``P(X > Y)``: the chance that a run of X scores above a run of Y on the same task (ties count
    half), averaged over tasks, with its stratified-bootstrap interval (anti-conservative for n < 5).

    Args:
        x, y: scores ``[runs, tasks]`` (or ``[runs]`` for one task); the run counts may differ.

    Returns:
        ``(probability, low, high)``.
    """
    _, metrics = require_rliable()
    x, y = _as_scores(x), _as_scores(y)
    if x.shape[1] != y.shape[1]:
        raise ValueError(f"x and y must cover the same tasks, got {x.shape[1]} and {y.shape[1]} columns")
    return _interval(x, y, metrics.probability_of_improvement, reps, seed, confidence)


def _exact(n_x: int, n_y: int) -> bool:
    return math.comb(n_x + n_y, n_x) <= EXACT_LIMIT


def mann_whitney_p(x, y, seed: int = 0) -> float:
    """Two-sided Mann-Whitney U p-value of runs ``x [n_x]`` against ``y [n_y]``: exact (scipy's
    ``method="exact"``) without ties, the exact permutation distribution of U with ties (9999 seeded
    resamples beyond ``EXACT_LIMIT`` splits). 3 vs 3 complete separation: 2 / C(6, 3) = 0.1."""
    from scipy import stats

    x, y = np.asarray(x, dtype=np.float64).ravel(), np.asarray(y, dtype=np.float64).ravel()
    if np.unique(np.concatenate([x, y])).size == x.size + y.size and _exact(x.size, y.size):
        return float(stats.mannwhitneyu(x, y, alternative="two-sided", method="exact").pvalue)
    if min(x.size, y.size) < 2:  # scipy's permutation test needs two runs a cell: enumerate the splits here
        return _enumerated_u_p(x, y)
    method = stats.PermutationMethod(n_resamples=np.inf if _exact(x.size, y.size) else 9999, rng=seed)
    return float(stats.mannwhitneyu(x, y, alternative="two-sided", method=method).pvalue)


def _enumerated_u_p(x: np.ndarray, y: np.ndarray) -> float:
    """Two-sided exact p of Mann-Whitney's U (mid-ranks for ties) over every split of the pooled runs, as
    scipy's permutation method states it: twice the smaller tail share, at most 1."""
    from itertools import combinations

    from scipy.stats import rankdata

    ranks = rankdata(np.concatenate([x, y]))
    n, n_x = ranks.size, x.size

    def u(index) -> float:
        return float(ranks[list(index)].sum()) - n_x * (n_x + 1) / 2

    observed = u(range(n_x))
    splits = np.asarray([u(index) for index in combinations(range(n), n_x)])
    tails = min(np.mean(splits >= observed - 1e-9), np.mean(splits <= observed + 1e-9))
    return float(min(1.0, 2 * tails))


def permutation_p(x, y, seed: int = 0) -> float | None:
    """Two-sided permutation p-value of the difference of means of ``x [n_x]`` and ``y [n_y]``: every split
    of the pooled runs where there are at most ``EXACT_LIMIT`` (exact), else 9999 seeded resamples; None
    where a cell has a single run (scipy's test needs two)."""
    from scipy import stats

    x, y = np.asarray(x, dtype=np.float64).ravel(), np.asarray(y, dtype=np.float64).ravel()
    if min(x.size, y.size) < 2:
        return None
    result = stats.permutation_test(
        (x, y), lambda a, b, axis: a.mean(axis=axis) - b.mean(axis=axis), permutation_type="independent",
        vectorized=True, n_resamples=np.inf if _exact(x.size, y.size) else 9999, alternative="two-sided",
        rng=seed)
    return float(min(1.0, result.pvalue))


@dataclass(frozen=True)
class Comparison:
    """Cell X against cell Y (per-run scores of one task).

    Attributes:
        n_x, n_y: runs per cell; ``mean_x``, ``mean_y`` their means.
        difference: ``mean_x - mean_y`` with its bootstrap interval ``difference_low``, ``difference_high``.
        probability: ``P(X > Y)`` with its bootstrap interval ``probability_low``, ``probability_high``.
        p_mann_whitney: exact two-sided Mann-Whitney p; ``p_permutation``: two-sided permutation p of the
            difference of means (None where a cell has one run).
        confidence: the intervals' coverage.
    """

    n_x: int
    n_y: int
    mean_x: float
    mean_y: float
    difference: float
    difference_low: float
    difference_high: float
    probability: float
    probability_low: float
    probability_high: float
    p_mann_whitney: float
    p_permutation: float | None
    confidence: float = 0.95


def compare(x, y, reps: int = 2000, seed: int = 0, confidence: float = 0.95) -> Comparison:
    """Effect, intervals and p-values of cell ``x [n_x]`` against cell ``y [n_y]`` (per-run scores of one
    task; see the module docstring). rliable's bootstrap gives the intervals (``reps`` resamples from
    ``seed``), scipy the p-values."""
    x = np.asarray(x, dtype=np.float64).ravel()
    y = np.asarray(y, dtype=np.float64).ravel()
    if x.size == 0 or y.size == 0:
        raise ValueError(f"both cells need at least one run, got {x.size} and {y.size}")
    diff = _interval(x[:, None], y[:, None], lambda a, b: np.array([a.mean() - b.mean()]), reps, seed,
                     confidence)
    poi = probability_of_improvement(x, y, reps, seed, confidence)
    return Comparison(int(x.size), int(y.size), float(x.mean()), float(y.mean()), *diff, *poi,
                      mann_whitney_p(x, y, seed), permutation_p(x, y, seed), confidence)


@dataclass(frozen=True)
class Verdict:
    """``status`` is ``"holds"``, ``"does not hold"`` or ``"undecided"``; ``reason`` says why;
    ``direction`` is where the data point (``">"``, ``"<"`` or ``"="``, X against Y)."""

    status: str
    reason: str
    direction: str

    def __str__(self) -> str:
        return f"{self.status}: {self.reason}"


def verdict(comparison: Comparison, min_n: int = 5, alpha: float = 0.05, claim: str = ">") -> Verdict:
    """Whether the claim ``X > Y`` (``claim=">"``) or ``X < Y`` (``"<"``) holds.

    * too few runs (``min(n_x, n_y) < min_n``): "undecided", only a direction, whatever the p;
    * Mann-Whitney ``p < alpha`` with the effect in the claimed direction: "holds";
    * ``p < alpha`` with the effect in the opposite direction: "does not hold" (the opposite is significant);
    * otherwise "undecided" (``p >= alpha``).

    The direction is the sign of the difference of means (of ``P(X > Y) - 0.5`` where the means tie).
    """
    if claim not in (">", "<"):
        raise ValueError(f"claim must be '>' or '<', got {claim!r}")
    c = comparison
    sign = np.sign(c.difference) if c.difference != 0 else np.sign(c.probability - 0.5)
    direction = {1.0: ">", -1.0: "<", 0.0: "="}[float(sign)]
    p = c.p_mann_whitney
    if min(c.n_x, c.n_y) < min_n:
        return Verdict("undecided", f"too few seeds ({c.n_x} vs {c.n_y}, < {min_n}): a direction only",
                       direction)
    significant = "p < 0.001" if p < 0.0005 else f"p = {p:.3f} < {alpha:g}"
    if p < alpha and direction == claim:
        return Verdict("holds", significant, direction)
    if p < alpha and direction != "=":
        return Verdict("does not hold", f"the opposite is significant, {significant}", direction)
    return Verdict("undecided", f"p = {p:.2f} >= {alpha:g}", direction)
