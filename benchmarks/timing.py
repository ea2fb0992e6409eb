"""The one timing helper of the benchmarks, on ``torch.utils.benchmark``: seconds per call as a median with
its interquartile range.

Two ways to time, both reporting a :class:`Timing`:

* :func:`measure` (and :func:`per_second`): a function called again and again for about ``seconds``,
  through ``torch.utils.benchmark.Timer.blocked_autorange`` (or ``adaptive_autorange``, which stops once the
  IQR is within ``threshold`` of the median). The Timer picks a block size (calls per timed block) so that
  the clock's cost is negligible, times blocks until ``seconds`` have passed, and gives the median and IQR
  of the blocks' seconds per call. Its clock synchronises an accelerator (CUDA) before reading the time, so
  queued kernels count. It runs at the caller's ``torch.get_num_threads()`` (the Timer's own default, 1,
  is not applied).
* :func:`interleaved`: fixed loops of ``steps`` calls that must not be repeated behind the caller's back
  (an env following a trajectory, hooks that move it off and back), timed ``repeats`` times each, the
  loops' repeats interleaved (loop 1, loop 2, ..., loop 1, ...) so that a load change on a shared machine
  shifts all of them rather than one; with ``torch.utils.benchmark``'s synchronising clock.

Only torch is imported (the MAAC reference harness uses this in a process that must not import
``torchrl_damac``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import torch
from torch.utils.benchmark import Timer
from torch.utils.benchmark.utils.common import Measurement, TaskSpec
from torch.utils.benchmark.utils.timer import timer as clock

__all__ = ["Timing", "measure", "per_second", "Loop", "interleaved"]


@dataclass(frozen=True)
class Timing:
    """Seconds per call over the timed blocks (:func:`measure`) or repeats (:func:`interleaved`).

    Attributes:
        median: median seconds per call.
        iqr: interquartile range of the seconds per call (0 for a single block).
        best: the fastest block's (or repeat's) seconds per call.
        blocks: timed blocks (or repeats).
        calls: calls timed in all.
    """

    median: float
    iqr: float
    best: float
    blocks: int
    calls: int

    @property
    def per_second(self) -> float:
        """Calls per second at the median."""
        return 1.0 / self.median

    @property
    def spread(self) -> float:
        """IQR relative to the median."""
        return self.iqr / self.median

    @classmethod
    def of(cls, measurement: Measurement) -> "Timing":
        times = measurement.times
        return cls(measurement.median, measurement.iqr, min(times), len(times),
                   len(times) * measurement.number_per_run)


def measure(fn: Callable[[], object], seconds: float, *, warmup: int = 3, warmup_seconds: float = 0.0,
            adaptive: bool = False, threshold: float = 0.1) -> Timing:
    """Time ``fn()`` for about ``seconds`` (see the module docstring).

    ``warmup`` calls and then ``warmup_seconds`` of timed-and-discarded blocks run first. With ``adaptive``,
    ``Timer.adaptive_autorange`` times until the IQR is within ``threshold`` of the median, at least
    ``seconds / 10`` and at most ``seconds``.
    """
    for _ in range(warmup):
        fn()
    timer = Timer("fn()", globals={"fn": fn}, num_threads=torch.get_num_threads())
    if warmup_seconds > 0:
        timer.blocked_autorange(min_run_time=warmup_seconds)
    if adaptive:
        measurement = timer.adaptive_autorange(threshold, min_run_time=seconds / 10, max_run_time=seconds)
    else:
        measurement = timer.blocked_autorange(min_run_time=seconds)
    return Timing.of(measurement)


def per_second(fn: Callable[[], object], seconds: float, **options) -> float:
    """Calls per second of ``fn()`` at the median of :func:`measure` (same options)."""
    return measure(fn, seconds, **options).per_second


@dataclass
class Loop:
    """A timed loop ``run(count)`` with optional ``before()`` / ``after()`` hooks run outside the timing."""

    run: Callable[[int], None]
    before: Callable[[], None] | None = None
    after: Callable[[], None] | None = None


def interleaved(loops: dict[str, Loop], steps: int, repeats: int) -> dict[str, Timing]:
    """Per loop, the seconds per call of ``run(steps)`` over ``repeats`` timed repeats, the loops' repeats
    interleaved (see the module docstring); ``before`` and ``after`` run outside the timing."""
    raw: dict[str, list[float]] = {name: [] for name in loops}
    for _ in range(repeats):
        for name, loop in loops.items():
            if loop.before:
                loop.before()
            start = clock()
            loop.run(steps)
            raw[name].append(clock() - start)
            if loop.after:
                loop.after()
    return {name: Timing.of(Measurement(number_per_run=steps, raw_times=times,
                                        task_spec=TaskSpec(stmt=name, setup="")))
            for name, times in raw.items()}
