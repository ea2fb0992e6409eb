"""Our MAAC update against MAAC's public reference code, in alternating rounds, with the ratio per round.

This machine is shared and its speed drifts by tens of percent within minutes, so one measurement of
each side can put the two in different weather. Here every round times our update and then the
reference's, each in a fresh child process for the same window, at the same batch size and one
thread; the table prints each side's median and the median (and range) of the per-round ratios.

Ours: ``algo=maac`` through the ``Algorithm`` interface, one off-policy update (critic step, policy
step, ``SoftUpdate``) on one replay sample, the tuned runtime as the Trainer applies it (see
:mod:`benchmarks.update_throughput`). Reference: :mod:`benchmarks.maac_reference_harness` (its
``update_critic`` + ``update_policies`` + ``update_all_targets``, sampling excluded) on a checkout of
shariqiqbal2810/MAAC outside this repository. Observation size ``12 + 2n``: the Bottleneck's 18 at 3
agents, the Crossing Corridor's 24 at 6, the open map's at every n (:mod:`benchmarks.ad_hoc.fleet_scaling`).
Each side's rate is the median of :func:`benchmarks.timing.measure` over its window.

With ``--gemms`` each side's child also replays its update's layer GEMMs alone
(:mod:`benchmarks.ad_hoc.gemm_replay`: every ``mm``/``bmm``/``baddbmm`` of a network layer, same shapes and
strides, nothing else) and the table adds ``reference / our layer GEMMs alone``: how much faster than
the reference an update could be if everything but those GEMMs cost nothing. Both sides do the same
layer FLOPs (the FLOP columns), so that is a ceiling on the ratio for any implementation of these
networks at this batch size on this CPU, short of faster GEMMs.

Run: ``python -m benchmarks.ad_hoc.maac_vs_reference --maac-dir /tmp/MAAC [--agents 3 6] [--rounds 5]
[--seconds 3] [--gemms]``.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics

from .. import run_module
from ..timing import per_second
from ..update_throughput import algorithm_update, maac_reference_at


def obs_dim_for(n_agents: int) -> int:
    """One agent's observation size with ``n_agents`` agents, as ``make_env`` builds it (18 for the
    Bottleneck's 3, 24 for the Crossing Corridor's 6, 36 for 12 agents in the open map)."""
    return 12 + 2 * n_agents


def ours_child(n_agents: int, seconds: float, batch_size: int, gemms: bool) -> None:
    """Print our MAAC's updates/s (and with ``gemms`` its layer GEMMs' replay rate and FLOPs) as JSON
    (runs in a fresh process)."""
    import torch

    from torchrl_damac.runtime import tune_cpu_runtime

    from .gemm_replay import is_layer_product, product_flops, record_products, replay_rate

    torch.set_num_threads(1)
    tune_cpu_runtime()
    torch.manual_seed(0)
    update = algorithm_update("maac", n_agents, obs_dim_for(n_agents), batch_size)
    update()  # Adam's state
    result = {"ups": per_second(update, seconds)}
    if gemms:
        layers = [p for p in record_products(update) if is_layer_product(p)]
        result.update(layer_gemm_ups=replay_rate(layers, seconds),
                      layer_flops=sum(map(product_flops, layers)))
    print(json.dumps(result))


def ours_at(n_agents: int, seconds: float, batch_size: int, gemms: bool = False) -> dict:
    out = run_module(__spec__.name, "--child", "--agents", n_agents, "--seconds", seconds,
                     "--batch-size", batch_size, *(["--gemms"] if gemms else []))
    return json.loads(out.strip().splitlines()[-1])


def _cell(values: list[float], unit: str = "") -> str:
    return f"{statistics.median(values):.2f}{unit} ({min(values):.2f}-{max(values):.2f})"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--maac-dir", default=os.environ.get("MAAC_DIR"),
                        help="a checkout of shariqiqbal2810/MAAC outside this repository (or $MAAC_DIR)")
    parser.add_argument("--agents", type=int, nargs="+", default=[3, 6])
    parser.add_argument("--rounds", type=int, default=5, help="alternating rounds (ours, then the reference)")
    parser.add_argument("--seconds", type=float, default=3.0, help="timing window of each side in each round")
    parser.add_argument("--batch-size", type=int, default=1024)
    parser.add_argument("--gemms", action="store_true",
                        help="also replay each side's layer GEMMs alone (see the module docstring)")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    for key in ("rounds", "batch_size"):
        if getattr(args, key) < 1:
            parser.error(f"--{key.replace('_', '-')} must be >= 1, got {getattr(args, key)}")
    if args.child:
        ours_child(args.agents[0], args.seconds, args.batch_size, args.gemms)
        return
    if not args.maac_dir or not os.path.isdir(args.maac_dir):
        parser.error(f"--maac-dir must name a checkout of shariqiqbal2810/MAAC, got {args.maac_dir!r}")

    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"{os.cpu_count()} cores, batch {args.batch_size}, 1 thread, {args.rounds} rounds of "
          f"{args.seconds:g} s per side, load average before: {load}\n")
    rows = []
    for n in args.agents:
        ours, ref = [], []
        for _ in range(args.rounds):
            ours.append(ours_at(n, args.seconds, args.batch_size, args.gemms))
            ref.append(maac_reference_at(args.maac_dir, n, obs_dim_for(n), args.seconds, args.batch_size,
                                         args.gemms))
        rows.append((n, ours, ref))
    print(f"load average after: {', '.join(f'{x:.2f}' for x in os.getloadavg())}\n")
    print("| agents | obs dim | ours updates/s | reference updates/s | ours / reference per round |")
    print("|---|---|---|---|---|")
    for n, ours, ref in rows:
        ratios = [a["ups"] / b["ups"] for a, b in zip(ours, ref)]
        print(f"| {n} | {obs_dim_for(n)} | {_cell([a['ups'] for a in ours])} "
              f"| {_cell([b['ups'] for b in ref])} | {_cell(ratios, 'x')} |")
    if not args.gemms:
        return
    print("\nLayer GEMMs alone (each update's network-layer matrix products replayed without anything "
          "else):\n")
    print("| agents | layer GFLOP per update: ours / reference | ours: layer GEMMs alone /s "
          "| reference: layer GEMMs alone /s | ours: update / its GEMMs alone "
          "| reference: update / its GEMMs alone "
          "| reference / our layer GEMMs alone (the ceiling on ours / reference) |")
    print("|---|---|---|---|---|---|---|")
    for n, ours, ref in rows:
        cells = [f"{ours[0]['layer_flops'] / 1e9:.2f} / {ref[0]['layer_flops'] / 1e9:.2f}",
                 _cell([a["layer_gemm_ups"] for a in ours]), _cell([b["layer_gemm_ups"] for b in ref]),
                 _cell([a["ups"] / a["layer_gemm_ups"] for a in ours]),
                 _cell([b["ups"] / b["layer_gemm_ups"] for b in ref]),
                 _cell([a["layer_gemm_ups"] / b["ups"] for a, b in zip(ours, ref)], "x")]
        print(f"| {n} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
