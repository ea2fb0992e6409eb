"""Soak: train for 1M env steps at the paper preset and watch resident memory and the losses.

    python -m benchmarks.ad_hoc.soak [--env crossing_corridor] [--env-steps 1000000] [--every 100000]
                                     [overrides ...]

Every ``--every`` env steps it prints the process's resident memory (``VmRSS``), the bytes of replay
buffer filled so far (transitions held x bytes per transition; the storage is allocated once, at the
first ``extend``, and its pages become resident as they are first written), and their difference,
which is everything else: networks, optimiser state, env, allocator caches, Python. A leak shows as a
rising difference; a full buffer no longer grows. Any non-finite loss in a training episode's row is
counted and reported with its episode. No evaluation but the first and the last, no checkpoint.
"""
from __future__ import annotations

import argparse
import math
import tempfile
import time


def resident_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="crossing_corridor")
    parser.add_argument("--env-steps", type=int, default=1_000_000)
    parser.add_argument("--every", type=int, default=100_000)
    parser.add_argument("overrides", nargs="*")
    args = parser.parse_args(argv)

    from hydra import compose, initialize_config_module

    from torchrl_damac.envs import get_scenario
    from torchrl_damac.train import Trainer
    from torchrl_damac.train.app import to_run_config
    from torchrl_damac.train.config import register_configs

    steps = get_scenario(args.env).max_steps
    episodes = math.ceil(args.env_steps / steps)
    overrides = [f"env={args.env}", "experiment=paper", f"train.episodes={episodes}", "train.eval_every=0",
                 "train.checkpoint_every=0", "train.progress=false", "logger=none", *args.overrides]
    register_configs()
    with initialize_config_module(config_module="torchrl_damac.conf", version_base="1.3"):
        cfg = to_run_config(compose(config_name="config", overrides=overrides))
    print(f"soak: {args.env}, {episodes} episodes = {episodes * steps} env steps; {' '.join(overrides)}",
          flush=True)
    print("| env steps | episodes | updates | wall s | RSS MB | buffer filled MB | RSS - buffer MB "
          "| non-finite losses so far |")
    print("|---|---|---|---|---|---|---|---|", flush=True)
    state = {"next": args.every, "bad": [], "start": time.perf_counter()}
    with tempfile.TemporaryDirectory() as run_dir:
        trainer = Trainer(cfg, run_dir)
        trainer.save_checkpoint = lambda: None
        add = trainer.accounting.add

        def watched_add(batch, losses, counters):
            rows = add(batch, losses, counters)
            for row in rows:
                for key in ("loss_actor", "loss_qvalue", "return"):
                    value = row.get(key)
                    if isinstance(value, float) and not math.isfinite(value):
                        state["bad"].append((row["episode"], key, value))
            if counters["env_steps"] >= state["next"]:
                state["next"] += args.every
                buffer = trainer.buffer
                filled = 0.0
                if buffer is not None and len(buffer):
                    storage = buffer.storage._storage
                    per_item = sum(t[0].numel() * t.element_size() for t in storage.values(True, True))
                    filled = per_item * len(buffer) / 2**20
                rss = resident_mb()
                print(f"| {counters['env_steps']} | {counters['episodes']} | {counters['updates']} | "
                      f"{time.perf_counter() - state['start']:.0f} | {rss:.0f} | {filled:.0f} | "
                      f"{rss - filled:.0f} | "
                      f"{len(state['bad'])} |", flush=True)
            return rows

        trainer.accounting.add = watched_add
        trainer.train()
    if state["bad"]:
        print(f"\nnon-finite losses: {state['bad'][:20]}")
    else:
        print("\nno non-finite loss or return in any training episode")


if __name__ == "__main__":
    main()
