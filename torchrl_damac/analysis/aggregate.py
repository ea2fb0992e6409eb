"""Aggregate statistics over runs with rliable (Agarwal et al., NeurIPS 2021): the interquartile mean with
stratified-bootstrap intervals, and the probability of improvement.

Scores are arrays ``[runs, tasks]`` (a task is a scenario; a run is a seed). rliable's bootstrap
resamples runs within each task (stratified), so tasks with different return scales can be combined
in the probability of improvement, which compares runs within a task only. The IQM mixes tasks'
scores, so :func:`iqm_interval` is computed per task here: our scenarios' returns differ by an order
of magnitude and no normalisation of them is standard. With six seeds or fewer the intervals are wide;
say so where they are reported.

``pip install 'torchrl_damac[repro]'`` installs rliable (pandas < 3: rliable needs arch < 8, which
fails to import with pandas 3).
"""
from __future__ import annotations

import warnings
from contextlib import contextmanager
from typing import Mapping

import numpy as np

__all__ = ["iqm_interval", "probability_of_improvement", "require_rliable"]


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
def _quiet_bootstrap():
    """rliable hands arch a ``RandomState``, which arch >= 7 deprecates with a FutureWarning per call."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=FutureWarning, module=r"arch\..*")
        yield


def _as_scores(values) -> np.ndarray:
    scores = np.asarray(values, dtype=np.float64)
    if scores.ndim == 1:
        scores = scores[:, None]
    if scores.ndim != 2 or scores.shape[0] == 0:
        raise ValueError(f"scores must be [runs] or [runs, tasks] with at least one run, got shape {list(scores.shape)}")
    return scores


def iqm_interval(scores: Mapping[str, np.ndarray], reps: int = 2000, seed: int = 0,
                 confidence: float = 0.95) -> dict[str, tuple[float, float, float]]:
    """Interquartile mean of each method's scores and its stratified-bootstrap interval.

    Args:
        scores: ``{method: [runs] or [runs, tasks]}``, one task per call in our tables.
        reps: bootstrap resamples; ``seed`` fixes them (the same numbers on every call).

    Returns:
        ``{method: (iqm, low, high)}``.
    """
    library, metrics = require_rliable()
    score_dict = {k: _as_scores(v) for k, v in scores.items()}
    with _quiet_bootstrap():
        point, interval = library.get_interval_estimates(
            score_dict, lambda x: np.array([metrics.aggregate_iqm(x)]), reps=reps,
            confidence_interval_size=confidence, random_state=np.random.RandomState(seed))
    return {k: (float(point[k][0]), float(interval[k][0, 0]), float(interval[k][1, 0])) for k in score_dict}


def probability_of_improvement(x, y, reps: int = 2000, seed: int = 0,
                               confidence: float = 0.95) -> tuple[float, float, float]:
    """``P(X > Y)``: the chance that a run of X scores above a run of Y on the same task (ties count
    half), averaged over tasks, with its stratified-bootstrap interval.

    Args:
        x, y: scores ``[runs, tasks]`` (or ``[runs]`` for one task); the run counts may differ.

    Returns:
        ``(probability, low, high)``.
    """
    library, metrics = require_rliable()
    x, y = _as_scores(x), _as_scores(y)
    if x.shape[1] != y.shape[1]:
        raise ValueError(f"x and y must cover the same tasks, got {x.shape[1]} and {y.shape[1]} columns")
    with _quiet_bootstrap():
        point, interval = library.get_interval_estimates(
            {"x,y": (x, y)}, metrics.probability_of_improvement, reps=reps,
            confidence_interval_size=confidence, random_state=np.random.RandomState(seed))
    low, high = np.asarray(interval["x,y"], dtype=np.float64).ravel()
    return float(np.asarray(point["x,y"]).ravel()[0]), float(low), float(high)
