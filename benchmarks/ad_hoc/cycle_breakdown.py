"""Where a training run's time goes: collect, store, sample, update, log, evaluate.

    python -m benchmarks.ad_hoc.cycle_breakdown [--env bottleneck] [--episodes 200] [--threads 1]
                                                [overrides ...]

Trains one run of the app's :class:`~torchrl_damac.train.Trainer` (the paper preset, no evaluation
but the first and the last, no checkpoint) with timers around its phases, and prints a table:

* ``store``: ``Trainer._store`` (select the loss's keys, flatten, ``ReplayBuffer.extend``);
* ``sample``: ``ReplayBuffer.sample`` of one batch;
* ``update``: the algorithm's update on that batch (critic and actor steps, target update), plus the
  reward normalisation and shaping around it;
* ``log``: episode accounting, the CSV tables and the logger;
* ``evaluate``: the greedy evaluations (the first and the last) and the final figures;
* ``collect``: the rest of the loop, i.e. the collector: env steps, the lambda transform and the
  policy's forward passes.

Extra arguments are Hydra-style overrides of the run (``algo=maac``, ``env.num_envs=16``).
"""
from __future__ import annotations

import argparse
import functools
import os
import tempfile
import time
from collections import defaultdict


def timed(clock: dict, name: str, fn):
    """``fn`` with its wall time added to ``clock[name]`` (and its calls counted)."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            clock[name][0] += time.perf_counter() - start
            clock[name][1] += 1
    return wrapper


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="bottleneck")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("overrides", nargs="*", help="more app overrides (key=value)")
    args = parser.parse_args(argv)

    from hydra import compose, initialize_config_module

    from torchrl_damac.train import Trainer
    from torchrl_damac.train.app import to_run_config
    from torchrl_damac.train.config import register_configs

    overrides = [f"env={args.env}", "experiment=paper", f"train.episodes={args.episodes}",
                 "train.eval_every=0", "train.checkpoint_every=0", "train.progress=false", "logger=none",
                 f"train.threads={args.threads}", *args.overrides]
    register_configs()
    with initialize_config_module(config_module="torchrl_damac.conf", version_base="1.3"):
        cfg = to_run_config(compose(config_name="config", overrides=overrides))
    clock = defaultdict(lambda: [0.0, 0])
    with tempfile.TemporaryDirectory() as run_dir:
        trainer = Trainer(cfg, run_dir)
        trainer.save_checkpoint = lambda: None  # not a phase of training; the run writes none anyway
        if trainer.buffer is not None:
            trainer.buffer.sample = timed(clock, "sample", trainer.buffer.sample)
            trainer._store = timed(clock, "store", trainer._store)
        # update() calls sample() inside: its own time is reported without the sampling
        trainer.update = timed(clock, "update+sample", trainer.update)
        if trainer.algorithm.on_policy:
            trainer._learn_on_policy = timed(clock, "update+sample", trainer._learn_on_policy)
        trainer.accounting.add = timed(clock, "log", trainer.accounting.add)
        trainer.train_table.append = timed(clock, "log", trainer.train_table.append)
        trainer._record_evaluation = timed(clock, "evaluate", trainer._record_evaluation)
        trainer.write_figures = timed(clock, "evaluate", trainer.write_figures)
        start = time.perf_counter()
        trainer.train()
        total = time.perf_counter() - start
    phases = {
        "store": clock["store"][0],
        "sample": clock["sample"][0],
        "update": clock["update+sample"][0] - clock["sample"][0],
        "log": clock["log"][0],
        "evaluate": clock["evaluate"][0],
    }
    phases["collect (collector, env, lambda, policy)"] = total - sum(phases.values())
    calls = {"store": clock["store"][1], "sample": clock["sample"][1], "update": clock["update+sample"][1],
             "log": clock["log"][1], "evaluate": clock["evaluate"][1]}
    episodes = trainer.counters["episodes"]
    print(f"{cfg.algo.name} on {args.env}, {episodes} episodes, {trainer.counters['updates']} updates, "
          f"{trainer.counters['env_steps']} env steps, {args.threads} thread(s), {os.cpu_count()} cores, "
          f"load average {', '.join(f'{x:.2f}' for x in os.getloadavg())}; "
          f"overrides: {' '.join(overrides)}\n")
    print(f"total {total:.1f} s: {episodes / total:.2f} episodes/s "
          f"(excluding evaluation: {episodes / (total - phases['evaluate']):.2f})\n")
    print("| phase | seconds | share | ms per episode | calls | ms per call |")
    print("|---|---|---|---|---|---|")
    for name, seconds in sorted(phases.items(), key=lambda kv: -kv[1]):
        n = calls.get(name.split(" ")[0], 0)
        per_call = f"{1e3 * seconds / n:.2f}" if n else ""
        print(f"| {name} | {seconds:.2f} | {seconds / total:.0%} | {1e3 * seconds / episodes:.1f} "
              f"| {n or ''} | {per_call} |")


if __name__ == "__main__":
    main()
