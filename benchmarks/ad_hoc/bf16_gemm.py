"""bfloat16 GEMMs on this CPU: torch's native kernel, the float32 route of ``algo.precision=bf16``
(:mod:`torchrl_damac.modules.bf16_gemm`) and float32, at the update's shapes, one thread.

    python -m benchmarks.ad_hoc.bf16_gemm [--seconds 2]

Prints one row per shape (``bmm`` of ``[n, 128, k] x [n, k, 1024]``, the per-agent layers of a batch of
1024) with milliseconds per GEMM (the median of :func:`benchmarks.timing.measure` over ``--seconds / 3``)
and the ratios against float32 measured in the same run.
"""
from __future__ import annotations

import argparse
import os

import torch

from torchrl_damac.modules.bf16_gemm import Bf16GemmsViaFloat32, cpu_has_bf16_gemm

from ..timing import measure

SHAPES = [(3, 128, 128, 1024), (6, 128, 128, 1024), (3, 128, 64, 1024), (6, 128, 174, 1024)]


def ms_per_call(fn, seconds: float) -> float:
    return 1e3 * measure(fn, seconds / 3, warmup=1).median


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=2.0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"torch {torch.__version__}, {os.cpu_count()} cores, 1 thread, bfloat16 GEMM instructions: "
          f"{cpu_has_bf16_gemm()}, load average {', '.join(f'{x:.2f}' for x in os.getloadavg())}\n")
    print("| bmm shape [n, out, in] x [n, in, B] | float32 ms | bf16 native ms | bf16 through float32 ms "
          "| native / float32 | through float32 / float32 |")
    print("|---|---|---|---|---|---|")
    for n, out, k, batch in SHAPES:
        w, h = torch.randn(n, out, k), torch.randn(n, k, batch)
        wb, hb = w.bfloat16(), h.bfloat16()
        fp32 = ms_per_call(lambda: torch.bmm(w, h), args.seconds)
        native = ms_per_call(lambda: torch.bmm(wb, hb), args.seconds)
        mode = Bf16GemmsViaFloat32()

        def upcast():
            with mode:
                torch.bmm(wb, hb)

        routed = ms_per_call(upcast, args.seconds)
        print(f"| [{n}, {out}, {k}] x [{n}, {k}, {batch}] | {fp32:.2f} | {native:.2f} | {routed:.2f} "
              f"| {native / fp32:.1f}x | {routed / fp32:.2f}x |")


if __name__ == "__main__":
    main()
