"""Our MAAC update against MAAC's public reference code, in alternating rounds, with the ratio per round.

This machine is shared and its speed drifts by tens of percent within minutes, so one measurement of
each side can put the two in different weather. Here every round times our update and then the
reference's, each in a fresh child process for the same window, at the same batch size and one
thread; the table prints each side's median and the median (and range) of the per-round ratios.

Ours: ``algo=maac`` through the ``Algorithm`` interface, one off-policy update (critic step, policy
step, ``SoftUpdate``) on one replay sample, the tuned runtime as the Trainer applies it (see
``benchmarks/update_throughput.py``). Reference: ``benchmarks/maac_reference_harness.py`` (its
``update_critic`` + ``update_policies`` + ``update_all_targets``, sampling excluded) on a checkout of
shariqiqbal2810/MAAC outside this repository. Observation size ``12 + 2n``: the Bottleneck's 18 at 3
agents, the Crossing Corridor's 24 at 6, the open map's at every n (``benchmarks/fleet_scaling.py``).

Run: ``python benchmarks/maac_vs_reference.py --maac-dir /tmp/MAAC [--agents 3 6] [--rounds 5] [--seconds 3]``.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from update_throughput import algorithm_update, maac_reference_at, rate  # noqa: E402


def obs_dim_for(n_agents: int) -> int:
    """One agent's observation size with ``n_agents`` agents, as ``make_env`` builds it (18 for the
    Bottleneck's 3, 24 for the Crossing Corridor's 6, 36 for 12 agents in the open map)."""
    return 12 + 2 * n_agents


def ours_child(n_agents: int, seconds: float, batch_size: int) -> None:
    """Print our MAAC's updates/s as JSON (runs in a fresh process)."""
    import torch

    from torchrl_damac.runtime import tune_cpu_runtime

    torch.set_num_threads(1)
    tune_cpu_runtime()
    torch.manual_seed(0)
    update = algorithm_update("maac", n_agents, obs_dim_for(n_agents), batch_size)
    update()  # Adam's state
    print(json.dumps({"ups": rate(update, seconds)}))


def ours_at(n_agents: int, seconds: float, batch_size: int) -> float:
    cmd = [sys.executable, __file__, "--child", "--agents", str(n_agents), "--seconds", str(seconds),
           "--batch-size", str(batch_size)]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])["ups"]


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--maac-dir", default=os.environ.get("MAAC_DIR"),
                        help="a checkout of shariqiqbal2810/MAAC outside this repository (or $MAAC_DIR)")
    parser.add_argument("--agents", type=int, nargs="+", default=[3, 6])
    parser.add_argument("--rounds", type=int, default=5, help="alternating rounds (ours, then the reference)")
    parser.add_argument("--seconds", type=float, default=3.0, help="timing window of each side in each round")
    parser.add_argument("--batch-size", type=int, default=1024)
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    for key in ("rounds", "batch_size"):
        if getattr(args, key) < 1:
            parser.error(f"--{key.replace('_', '-')} must be >= 1, got {getattr(args, key)}")
    if args.child:
        ours_child(args.agents[0], args.seconds, args.batch_size)
        return
    if not args.maac_dir or not os.path.isdir(args.maac_dir):
        parser.error(f"--maac-dir must name a checkout of shariqiqbal2810/MAAC, got {args.maac_dir!r}")

    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"{os.cpu_count()} cores, batch {args.batch_size}, 1 thread, {args.rounds} rounds of {args.seconds:g} s "
          f"per side, load average before: {load}\n")
    rows = []
    for n in args.agents:
        ours, ref = [], []
        for _ in range(args.rounds):
            ours.append(ours_at(n, args.seconds, args.batch_size))
            ref.append(maac_reference_at(args.maac_dir, n, obs_dim_for(n), args.seconds, args.batch_size)["ups"])
        ratios = [a / b for a, b in zip(ours, ref)]
        rows.append((n, ours, ref, ratios))
    print(f"load average after: {', '.join(f'{x:.2f}' for x in os.getloadavg())}\n")
    print("| agents | obs dim | ours updates/s (median, range) | reference updates/s (median, range) "
          "| ours / reference per round (median, range) |")
    print("|---|---|---|---|---|")
    for n, ours, ref, ratios in rows:
        cells = [f"{statistics.median(v):.2f} ({min(v):.2f}-{max(v):.2f})" for v in (ours, ref)]
        cells.append(f"{statistics.median(ratios):.2f}x ({min(ratios):.2f}-{max(ratios):.2f})")
        print(f"| {n} | {obs_dim_for(n)} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
