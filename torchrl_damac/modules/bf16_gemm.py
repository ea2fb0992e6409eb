"""bfloat16 GEMMs computed through float32 on CPUs that have no bfloat16 GEMM instructions.

A bfloat16 GEMM on hardware that has one (AMX or AVX512-BF16 on x86, tensor cores on a GPU)
multiplies bfloat16 operands, accumulates in float32 and rounds the result to bfloat16. A product of
two bfloat16 numbers is exact in float32 (8 + 8 significant bits fit in 24), so upcasting the
operands, multiplying in float32 and rounding the result gives the same numbers up to the order of
the float32 summation. Where the CPU lacks those instructions (AVX2 only), torch's bfloat16 GEMM takes
a slow generic path, many times a float32 GEMM's time (``python -m benchmarks.ad_hoc.bf16_gemm``
measures both on the CPU at hand; benchmarks/RESULTS.md, section "bfloat16: its effect on learning").

:func:`bf16_gemms` returns a context manager under which every GEMM on bfloat16 CPU tensors
(``bmm``, ``baddbmm``, ``matmul``, ``mm``, ``addmm``, ``linear``, ``@``) is computed that way; every
other op still runs in bfloat16. Autograd records the float32 GEMM between two casts, so the backward's
GEMMs also take bfloat16 operands (the incoming gradient is cast from bfloat16) and round their results
to bfloat16 (the cast's backward): the numbers of a bfloat16 backward, at float32 speed.
``algo.precision=bf16`` then trains with bfloat16's arithmetic on any CPU, which is what measuring its
effect on learning needs; on CPUs with bfloat16 GEMMs (and on GPUs) the context changes nothing.
"""
from __future__ import annotations

import contextlib

import torch
import torch.nn.functional as F
from torch.overrides import TorchFunctionMode

__all__ = ["Bf16GemmsViaFloat32", "bf16_gemms", "cpu_has_bf16_gemm"]

# out-of-place GEMMs: every tensor argument upcast, the result rounded to bfloat16
_GEMMS = {
    torch.bmm, torch.baddbmm, torch.matmul, torch.mm, torch.addmm, F.linear,
    torch.Tensor.bmm, torch.Tensor.baddbmm, torch.Tensor.matmul, torch.Tensor.mm, torch.Tensor.addmm,
    torch.Tensor.__matmul__,
}
# in-place ones: the out-of-place result copied into ``self``
_INPLACE_GEMMS = {torch.Tensor.baddbmm_: torch.baddbmm, torch.Tensor.addmm_: torch.addmm}


def cpu_has_bf16_gemm() -> bool:
    """Whether this CPU has bfloat16 GEMM instructions (AVX512-BF16 or AMX) that torch's CPU kernels use."""
    return bool(torch.cpu._is_avx512_bf16_supported() or torch.cpu._is_amx_tile_supported())


def _upcast(value):
    if isinstance(value, torch.Tensor) and value.dtype == torch.bfloat16:
        return value.float()
    return value


def _is_bf16_cpu(value) -> bool:
    return isinstance(value, torch.Tensor) and value.dtype == torch.bfloat16 and value.device.type == "cpu"


class Bf16GemmsViaFloat32(TorchFunctionMode):
    """The torch-function mode behind :func:`bf16_gemms` (see the module docstring)."""

    def __torch_function__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        # the mode is off inside this method, so the calls below run as written
        if func in _GEMMS or func in _INPLACE_GEMMS:
            tensors = [a for a in (*args, *kwargs.values()) if isinstance(a, torch.Tensor)]
            if tensors and all(_is_bf16_cpu(t) for t in tensors):
                up_args = [_upcast(a) for a in args]
                up_kwargs = {k: _upcast(v) for k, v in kwargs.items()}
                if func in _INPLACE_GEMMS:
                    result = _INPLACE_GEMMS[func](*up_args, **up_kwargs).to(torch.bfloat16)
                    return args[0].copy_(result)
                return func(*up_args, **up_kwargs).to(torch.bfloat16)
        return func(*args, **kwargs)


def bf16_gemms(dtype: torch.dtype | None,
               device: torch.device | str | None) -> contextlib.AbstractContextManager:
    """The context for a forward computing in ``dtype`` on ``device``.

    :class:`Bf16GemmsViaFloat32` for bfloat16 on a CPU without bfloat16 GEMMs (see
    :func:`cpu_has_bf16_gemm`), otherwise a context that does nothing.
    """
    if dtype == torch.bfloat16 and torch.device(device or "cpu").type == "cpu" and not cpu_has_bf16_gemm():
        return Bf16GemmsViaFloat32()
    return contextlib.nullcontext()
