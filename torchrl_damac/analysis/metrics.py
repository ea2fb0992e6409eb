"""The paper's two training-efficiency metrics (Table I), measured honestly over evaluation curves.

Per seed, the evaluation-return curve is smoothed by a trailing moving average over ``window``
evaluations. *Highest reward* is the maximum of the smoothed curve; over seeds we report mean and
standard deviation (ddof=1). *Episodes to X%* uses the threshold ``R0 + X (R_max - R0)`` (``R0`` the
first evaluation, so the threshold is meaningful for negative returns too, where ``X * R_max`` is
not) and is the first evaluation episode from which the smoothed curve stays at or above it for
``hold`` consecutive evaluations; a run that never gets there is *censored* (``None``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .plots import moving_average

__all__ = ["RunSummary", "episodes_to_fraction", "highest_reward", "summarise_run", "mean_std"]


def highest_reward(returns: Sequence[float], window: int = 5) -> float:
    """Maximum of the trailing moving average of an evaluation-return curve."""
    return float(np.max(moving_average(np.asarray(returns, dtype=np.float64), window)))


def episodes_to_fraction(episodes: Sequence[float], returns: Sequence[float], fraction: float, r_max: float,
                         window: int = 5, hold: int = 3) -> float | None:
    """First episode from which the smoothed curve stays >= ``R0 + fraction (r_max - R0)`` for ``hold`` evaluations.

    ``r_max`` is the reference highest reward (the run's own, or the best over runs as in the paper's
    Table III). Returns ``None`` when the curve never holds the threshold (a censored run).
    """
    episodes = np.asarray(episodes, dtype=np.float64)
    smooth = moving_average(np.asarray(returns, dtype=np.float64), window)
    threshold = smooth[0] + fraction * (r_max - smooth[0])
    above = smooth >= threshold
    for k in range(len(above) - hold + 1):
        if above[k:k + hold].all():
            return float(episodes[k])
    return None


@dataclass
class RunSummary:
    highest: float
    episodes_to_95: float | None
    first: float
    last: float
    episodes: float


def summarise_run(episodes: Sequence[float], returns: Sequence[float], window: int = 5, hold: int = 3) -> RunSummary:
    """Highest smoothed reward and episodes to 95% of the run's own highest reward."""
    best = highest_reward(returns, window)
    return RunSummary(
        highest=best,
        episodes_to_95=episodes_to_fraction(episodes, returns, 0.95, best, window, hold),
        first=float(returns[0]),
        last=float(np.mean(np.asarray(returns[-window:], dtype=np.float64))),
        episodes=float(episodes[-1]),
    )


def mean_std(values: Sequence[float]) -> tuple[float, float]:
    """Mean and sample standard deviation (ddof=1; 0 for a single value)."""
    v = np.asarray(values, dtype=np.float64)
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0
