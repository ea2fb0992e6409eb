"""Seeds side by side in one process against one process per seed, timed as whole processes.

    python -m benchmarks.ad_hoc.multi_seed [--seeds 6] [--episodes 48] [--repeats 3] [--env bottleneck]
                                           [--parallel 2] [--method damac]

Two ways to train seeds ``0 .. S-1`` of the paper preset (``--method``: a ``conf/method`` name, DAMAC by
default; no evaluation but the first and the last, no checkpoint but the last), each timed from the
first process's start to the last one's end:

* **separate**: S processes of ``damac-train seed=k`` (one thread each), ``--parallel`` at a time (a
  new one starts when one ends), as a sweep on this machine would run them;
* **num_seeds**: one process of ``damac-train train.num_seeds=S seed=0`` with ``--parallel`` threads.

The two alternate (separate, num_seeds, separate, ...) so that a drift of the machine's speed hits
both. Printed: each repeat's wall times, the medians, seed-episodes per second, and the ratio
separate / num_seeds per repeat (> 1: num_seeds is faster). The training loops' own time (the
``wall_time`` column of train.csv, without start-up and final figures) is printed beside it.
"""
from __future__ import annotations

import argparse
import csv
import os
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path


def _train(run_dir: Path, overrides: list[str]) -> None:
    command = [sys.executable, "-m", "torchrl_damac.train", f"hydra.run.dir={run_dir}", *overrides]
    result = subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if result.returncode:
        raise SystemExit(f"multi_seed: {' '.join(command)} failed:\n{result.stderr[-2000:]}")


def _loop_seconds(train_csv: Path) -> float:
    with train_csv.open() as f:
        return float(list(csv.DictReader(f))[-1]["wall_time"])


def separate(root: Path, seeds: int, parallel: int, common: list[str]) -> tuple[float, float]:
    """Wall seconds of ``seeds`` single-seed processes, ``parallel`` at a time; and their loops' summed
    seconds."""
    start = time.perf_counter()
    with ThreadPoolExecutor(parallel) as pool:
        list(pool.map(lambda k: _train(root / f"seed{k}", [*common, f"seed={k}", "train.threads=1"]),
                      range(seeds)))
    wall = time.perf_counter() - start
    return wall, sum(_loop_seconds(root / f"seed{k}" / "train.csv") for k in range(seeds)) / parallel


def side_by_side(root: Path, seeds: int, threads: int, common: list[str]) -> tuple[float, float]:
    """Wall seconds of one ``train.num_seeds=seeds`` process; and its loop's seconds."""
    start = time.perf_counter()
    _train(root, [*common, "seed=0", f"train.num_seeds={seeds}", f"train.threads={threads}"])
    return time.perf_counter() - start, _loop_seconds(root / "seed0" / "train.csv")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=6)
    parser.add_argument("--episodes", type=int, default=48, help="training episodes per seed")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--env", default="bottleneck")
    parser.add_argument("--parallel", type=int, default=2,
                        help="separate processes at a time, and num_seeds' threads")
    parser.add_argument("--method", default="damac",
                        help="a conf/method preset (damac, damac_ent, maac, coma, maddpg)")
    args = parser.parse_args(argv)
    common = [f"env={args.env}", "experiment=paper", f"method={args.method}",
              f"train.episodes={args.episodes}", "train.eval_every=0", "train.checkpoint_every=0",
              "train.progress=false", "logger=none"]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.repeats):
            a = separate(Path(tmp) / f"separate{k}", args.seeds, args.parallel, common)
            b = side_by_side(Path(tmp) / f"num_seeds{k}", args.seeds, args.parallel, common)
            rows.append((a, b))
            print(f"repeat {k + 1}: separate {a[0]:.1f} s, num_seeds {b[0]:.1f} s, ratio {a[0] / b[0]:.2f}",
                  flush=True)
    seed_episodes = args.seeds * args.episodes
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"\n{args.seeds} seeds x {args.episodes} episodes of {args.env} (paper preset, "
          f"method={args.method}), {args.parallel} processes at a time vs one process with "
          f"{args.parallel} threads; {os.cpu_count()} cores, load {load}\n")
    print("| way | wall s per repeat | median wall s | seed-episodes/s | median loop s |")
    print("|---|---|---|---|---|")
    for name, index in (("separate processes", 0), ("train.num_seeds", 1)):
        walls = [r[index][0] for r in rows]
        loops = [r[index][1] for r in rows]
        print(f"| {name} | {', '.join(f'{w:.1f}' for w in walls)} | {statistics.median(walls):.1f} | "
              f"{seed_episodes / statistics.median(walls):.2f} | {statistics.median(loops):.1f} |")
    ratios = [a[0] / b[0] for a, b in rows]
    loop_ratios = [a[1] / b[1] for a, b in rows]
    print(f"\nseparate / num_seeds, whole processes: {', '.join(f'{r:.2f}' for r in ratios)} "
          f"(median {statistics.median(ratios):.2f}); training loops only: "
          f"{', '.join(f'{r:.2f}' for r in loop_ratios)} (median {statistics.median(loop_ratios):.2f})")


if __name__ == "__main__":
    main()
