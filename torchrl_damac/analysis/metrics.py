"""The paper's two training-efficiency metrics (Tables I-III), as the paper defines them, and an absolute
threshold beside them that does not depend on a run's own best.

Inputs are greedy-evaluation curves: per run, ``episodes [K]`` (the training episodes at each of its
``K`` evaluations) and ``returns [K]`` (the mean greedy return of each evaluation; ``success [K]`` the
share of agents at their goal at the end of the greedy episodes).

**Smoothing.** Each run's curve is smoothed by a trailing moving average (:func:`moving_average`, shorter
windows at the start) whose window is clipped to the run's number of evaluations *after the untrained
one*: ``min(window, K - 1)`` (at least 1), see :func:`effective_window`. A short run (``K`` = 4 at the small
scale's Crossing Corridor) is therefore smoothed over 3 evaluations, so that no full window of it has to
include the untrained evaluation at episode 0; the clipped window is printed with the tables.

**The paper's metrics** (section V-B, "using the average of 6 independent simulations"):

* *highest reward* (:func:`highest_reward`): the maximum of the **curve averaged over the runs** (each
  run smoothed first; the runs are cut to the evaluations they all have). The paper does not say
  whether its "± std" is the std over runs at that maximum or that of per-run maxima; we implement the
  first reading (the averaged curve's maximum, with the std over runs at that evaluation,
  :attr:`CellCurve.highest`), which is the one its "epochs for 95%" are read off, and offer the second
  (:func:`per_run_highest`, each run's own maximum; mean ± std over runs) as the per-run score that the
  statistics compare (:mod:`torchrl_damac.analysis.aggregate`).
* *episodes to 95%* (:func:`episodes_to_fraction_of_max`): the first evaluation episode at which the
  averaged curve reaches ``0.95 x highest`` (Table III: ``0.9 x h_rew``, the highest over all betas). It
  is **defined only where the reference maximum is positive**: for a maximum ``<= 0`` a fraction of it is
  not "most of the way up" (``0.95 x -70 = -66.5`` lies *above* ``-70``), and the result says
  "undefined" with that reason; a curve that never reaches the threshold is "not reached".

**The absolute threshold** (:func:`time_to_success`): the first evaluation at which greedy success is
``>= level`` (0.5 and 0.9 in the tables), per run. A run that never gets there is *censored* at its
budget (its last evaluation: ``(budget, censored=True)``), never dropped; over seeds
:func:`summarise_times` gives the Kaplan-Meier median (scipy) and the count reached/total, or
"median > budget" where fewer than half of the runs got there.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

__all__ = ["moving_average", "effective_window", "smooth", "CellCurve", "mean_curve", "highest_reward",
           "per_run_highest", "Threshold", "episodes_to_fraction_of_max", "TimeToEvent", "time_to_success",
           "SurvivalSummary", "summarise_times", "mean_std"]


def moving_average(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average of ``values [K]`` (shorter windows at the start), same length; no clipping
    of ``window`` (see :func:`smooth` for the metrics' clipped one)."""
    values = np.asarray(values, dtype=np.float64)
    if window <= 1 or values.size == 0:
        return values
    csum = np.cumsum(np.insert(values, 0, 0.0))
    idx = np.arange(1, values.size + 1)
    lo = np.maximum(0, idx - window)
    return (csum[idx] - csum[lo]) / (idx - lo)


def effective_window(window: int, n_evaluations: int) -> int:
    """The smoothing window for a curve of ``n_evaluations``: ``window`` clipped to the evaluations after
    the untrained one, ``min(window, n_evaluations - 1)``, and at least 1."""
    return max(1, min(int(window), int(n_evaluations) - 1))


def smooth(values: Sequence[float], window: int = 5) -> np.ndarray:
    """``values [K]`` smoothed by :func:`moving_average` over ``effective_window(window, K)``."""
    values = np.asarray(values, dtype=np.float64)
    return moving_average(values, effective_window(window, values.size))


@dataclass(frozen=True)
class CellCurve:
    """The smoothed curves of one cell's runs on the evaluations they all have.

    Attributes:
        episodes: ``[K]`` the evaluation episodes common to the runs (the shortest run's).
        per_run: ``[R, K]`` each run's smoothed return.
        window: the smoothing window used (clipped, :func:`effective_window`).
    """

    episodes: np.ndarray
    per_run: np.ndarray
    window: int

    @property
    def n_runs(self) -> int:
        return int(self.per_run.shape[0])

    @property
    def mean(self) -> np.ndarray:
        """``[K]`` the curve averaged over the runs."""
        return self.per_run.mean(axis=0)

    @property
    def std(self) -> np.ndarray:
        """``[K]`` the standard deviation over runs (ddof = 1; 0 for a single run)."""
        return self.per_run.std(axis=0, ddof=1) if self.n_runs > 1 else np.zeros(self.per_run.shape[1])

    @property
    def highest(self) -> tuple[float, float, float]:
        """``(maximum of the averaged curve, std over runs there, its episode)``: the tables' highest
        reward."""
        k = int(np.argmax(self.mean))
        return float(self.mean[k]), float(self.std[k]), float(self.episodes[k])


def mean_curve(episodes: Sequence[Sequence[float]], returns: Sequence[Sequence[float]],
               window: int = 5) -> CellCurve:
    """The runs' smoothed curves on their common evaluations (see :class:`CellCurve`).

    Args:
        episodes: per run, ``[K_r]`` its evaluation episodes; the runs must share one schedule (a run may
            stop early, e.g. one still training): they are cut to the shortest, ``K = min K_r``.
        returns: per run, ``[K_r]`` its mean greedy returns.
        window: the nominal smoothing window, clipped to ``K - 1`` (:func:`effective_window`).
    """
    if len(episodes) == 0 or len(episodes) != len(returns):
        raise ValueError(f"need one episodes and one returns array per run, got {len(episodes)} and "
                         f"{len(returns)}")
    k = min(len(e) for e in episodes)
    if k == 0:
        raise ValueError("a run has no evaluation")
    common = np.asarray(episodes[0][:k], dtype=np.float64)
    for e in episodes[1:]:
        if not np.array_equal(np.asarray(e[:k], dtype=np.float64), common):
            raise ValueError("the runs evaluate at different episodes; a cell's runs must share one "
                             f"schedule: {list(common)} and {list(np.asarray(e[:k]))}")
    w = effective_window(window, k)
    per_run = np.stack([moving_average(np.asarray(r[:k], dtype=np.float64), w) for r in returns])
    return CellCurve(common, per_run, w)


def highest_reward(returns, window: int = 5) -> float:
    """The paper's highest reward: the maximum of the curve averaged over runs.

    Args:
        returns: ``[K]`` one run's evaluation returns, or ``[R, K]`` (R runs on one schedule): each run is
            smoothed over ``effective_window(window, K)`` evaluations, then averaged over runs.
    """
    values = np.asarray(returns, dtype=np.float64)
    values = values[None] if values.ndim == 1 else values
    if values.ndim != 2 or values.size == 0:
        raise ValueError(f"returns must be [K] or [R, K] with K > 0, got shape {list(values.shape)}")
    w = effective_window(window, values.shape[1])
    return float(np.max(np.mean([moving_average(r, w) for r in values], axis=0)))


def per_run_highest(returns: Sequence[Sequence[float]], window: int = 5) -> list[float]:
    """Each run's own highest reward: the maximum of its smoothed curve (``returns``: per run ``[K_r]``).
    Averaged as mean ± std, the other reading of the paper's "± std"; the per-run score compared by the
    statistics."""
    return [float(np.max(smooth(r, window))) for r in returns]


@dataclass(frozen=True)
class Threshold:
    """When an averaged curve first reaches ``fraction x reference``.

    Attributes:
        episode: the first evaluation episode at or above the threshold; None when not reached or undefined.
        threshold: ``fraction x reference``; None when undefined.
        reason: None when reached; ``"not reached by episode N"`` or ``"undefined: ..."`` otherwise.
    """

    episode: float | None
    threshold: float | None
    reason: str | None = None

    @property
    def defined(self) -> bool:
        return self.threshold is not None

    def __str__(self) -> str:
        if self.episode is not None:
            return f"{self.episode:.0f}"
        return self.reason or "-"


def episodes_to_fraction_of_max(episodes: Sequence[float], curve: Sequence[float], fraction: float = 0.95,
                                reference: float | None = None) -> Threshold:
    """The paper's "epochs for 95% reward": the first evaluation at which ``curve`` reaches
    ``fraction x reference``.

    Args:
        episodes: ``[K]`` evaluation episodes.
        curve: ``[K]`` the averaged (smoothed) curve, :attr:`CellCurve.mean`.
        fraction: 0.95 (Tables I, II) or 0.9 (Table III).
        reference: the highest reward to take the fraction of; the curve's own maximum when None (Table III
            passes ``h_rew``, the highest over all betas). Must be positive, else the result is undefined.
    """
    episodes = np.asarray(episodes, dtype=np.float64)
    curve = np.asarray(curve, dtype=np.float64)
    reference = float(np.max(curve)) if reference is None else float(reference)
    if not reference > 0:
        return Threshold(None, None, f"undefined ({reference:.0f} <= 0)")
    threshold = fraction * reference
    above = np.flatnonzero(curve >= threshold)
    if above.size == 0:
        return Threshold(None, threshold, f"not reached by {episodes[-1]:.0f}")
    return Threshold(float(episodes[above[0]]), threshold)


@dataclass(frozen=True)
class TimeToEvent:
    """One run's time to an absolute threshold, survival-style.

    Attributes:
        episodes: the first evaluation episode at the threshold, or the budget when ``censored``.
        censored: the run never got there within its budget.
        wall_time: the same in seconds of training wall time (None where the run has no wall-time column).
    """

    episodes: float
    censored: bool
    wall_time: float | None = None


def time_to_success(episodes: Sequence[float], success: Sequence[float], level: float = 0.5,
                    wall_time: Sequence[float] | None = None, budget: float | None = None) -> TimeToEvent:
    """Episodes (and wall time) until greedy success first holds ``>= level``.

    Args:
        episodes: ``[K]`` evaluation episodes; ``success``: ``[K]`` greedy success at each (no smoothing).
        level: the threshold (0.5, 0.9).
        wall_time: ``[K]`` training wall time (s) at each evaluation, or None.
        budget: where a run that never gets there is censored; its last evaluation when None (what is
            known of a run still training).
    """
    episodes = np.asarray(episodes, dtype=np.float64)
    success = np.asarray(success, dtype=np.float64)
    hit = np.flatnonzero(success >= level - 1e-9)
    wall = None if wall_time is None else np.asarray(wall_time, dtype=np.float64)
    if hit.size:
        k = int(hit[0])
        return TimeToEvent(float(episodes[k]), False, None if wall is None else float(wall[k]))
    return TimeToEvent(float(episodes[-1] if budget is None else budget), True,
                       None if wall is None else float(wall[-1]))


@dataclass(frozen=True)
class SurvivalSummary:
    """Times to an event over seeds with censoring handled (Kaplan-Meier).

    Attributes:
        median: the Kaplan-Meier median (the first time the survival curve drops to <= 0.5); None when it
            stays above 0.5, i.e. the median is beyond ``bound``.
        bound: the largest time observed (the budget of the censored runs).
        reached, total: runs that got there, and all runs.
    """

    median: float | None
    bound: float
    reached: int
    total: int

    def format(self, unit: str = "", scale: float = 1.0, digits: int = 0) -> str:
        """``"420 (2/3)"``, or ``"> 1000 (1/3)"`` where the median lies beyond the budget."""
        value = self.median if self.median is not None else self.bound
        text = f"{value / scale:.{digits}f}{unit}"
        return f"{text if self.median is not None else '> ' + text} ({self.reached}/{self.total})"

    def __str__(self) -> str:
        return self.format()


def summarise_times(times: Sequence[float], censored: Sequence[bool]) -> SurvivalSummary:
    """The Kaplan-Meier median (``scipy.stats.ecdf`` on right-censored data) of per-run ``times [R]``, of
    which ``censored [R]`` never reached the threshold (their time is the budget)."""
    from scipy import stats

    times = np.asarray(times, dtype=np.float64)
    censored = np.asarray(censored, dtype=bool)
    if times.size == 0:
        raise ValueError("no runs")
    reached = int((~censored).sum())
    bound = float(times.max())
    if reached == 0:
        return SurvivalSummary(None, bound, 0, int(times.size))
    sf = stats.ecdf(stats.CensoredData(uncensored=times[~censored], right=times[censored])).sf
    below = np.flatnonzero(sf.probabilities <= 0.5 + 1e-12)
    median = float(sf.quantiles[below[0]]) if below.size else None
    return SurvivalSummary(median, bound, reached, int(times.size))


def mean_std(values: Sequence[float]) -> tuple[float, float]:
    """Mean and sample standard deviation (ddof=1; 0 for a single value) of ``values [R]``."""
    v = np.asarray(values, dtype=np.float64)
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0

