""":mod:`benchmarks.timing`: what its two ways of timing report, and that they leave the caller's settings
and the order of its loops as they were."""
import math

import torch

from benchmarks import timing


def test_measure_reports_the_median_and_spread_of_blocks_at_the_callers_threads():
    calls, threads = [], []

    def fn():
        calls.append(1)
        threads.append(torch.get_num_threads())
        sum(range(2000))

    before = torch.get_num_threads()
    timed = timing.measure(fn, 0.05, warmup=2)
    assert torch.get_num_threads() == before and set(threads) == {before}  # not the Timer's default of 1
    assert timed.calls >= timed.blocks >= 1 and len(calls) >= 2 + timed.calls  # warm-up calls untimed
    assert 0 < timed.best <= timed.median and timed.iqr >= 0 and math.isfinite(timed.spread)
    assert timed.per_second == 1 / timed.median
    assert timing.per_second(fn, 0.02, adaptive=True) > 0


def test_interleaved_alternates_the_loops_and_keeps_hooks_out_of_the_timing():
    seen = []
    loops = {"a": timing.Loop(lambda count: seen.append(("a", count)),
                              before=lambda: seen.append("before a")),
             "b": timing.Loop(lambda count: seen.append(("b", count)),
                              after=lambda: seen.append("after b"))}
    timed = timing.interleaved(loops, steps=4, repeats=2)
    assert seen == ["before a", ("a", 4), ("b", 4), "after b"] * 2  # each run once per repeat, no warm-up
    assert set(timed) == {"a", "b"}
    assert all(t.blocks == 2 and t.calls == 8 and 0 < t.best <= t.median for t in timed.values())
