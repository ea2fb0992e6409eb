"""The attention critic's two computations of the attention, in one process, in alternating windows.

``AttentionCritic`` forms the attention's per-(sample, head) dot products either as broadcast
elementwise products with the batch innermost, or as one small ``bmm`` per sample and head; which
one is chosen by the size of the broadcast products (``_BROADCAST_MAX_ELEMENTS`` in
``torchrl_damac/modules/attention_critic.py``). This times MAAC's whole update (as
``python -m benchmarks.update_throughput --algorithms`` does: one thread, batch 1024, tuned runtime) with
each computation forced, alternating windows of ``--seconds`` (each timed by
:func:`benchmarks.timing.per_second`) so that both see the same machine, and prints the median ratio.

Run: ``python -m benchmarks.ad_hoc.attention_paths [--agents 3 4 6 8] [--rounds 8] [--seconds 1]``.
"""
from __future__ import annotations

import argparse
import statistics

import torch

import torchrl_damac.modules.attention_critic as attention_critic
from torchrl_damac.runtime import tune_cpu_runtime

from ..timing import per_second
from ..update_throughput import algorithm_update

ALWAYS, NEVER = 1 << 62, 0  # values of _BROADCAST_MAX_ELEMENTS forcing the broadcast and the bmm path


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--agents", type=int, nargs="+", default=[3, 4, 6, 8])
    parser.add_argument("--rounds", type=int, default=8)
    parser.add_argument("--seconds", type=float, default=1.0)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    tune_cpu_runtime()
    default = attention_critic._BROADCAST_MAX_ELEMENTS
    print("| agents | broadcast updates/s | bmm updates/s | broadcast / bmm (median, range) | default path |")
    print("|---|---|---|---|---|")
    for n in args.agents:
        torch.manual_seed(0)
        update = algorithm_update("maac", n, 12 + 2 * n, 1024)
        update()
        broadcast, bmm = [], []
        for _ in range(args.rounds):
            for limit, out in ((ALWAYS, broadcast), (NEVER, bmm)):
                attention_critic._BROADCAST_MAX_ELEMENTS = limit
                out.append(per_second(update, args.seconds, warmup=1))
        attention_critic._BROADCAST_MAX_ELEMENTS = default
        ratios = [a / b for a, b in zip(broadcast, bmm)]
        chosen = "broadcast" if attention_critic._attends_by_broadcast(1, n, 128, 1024) else "bmm"
        print(f"| {n} | {statistics.median(broadcast):.2f} | {statistics.median(bmm):.2f} "
              f"| {statistics.median(ratios):.2f}x ({min(ratios):.2f}-{max(ratios):.2f}) | {chosen} |")


if __name__ == "__main__":
    main()
