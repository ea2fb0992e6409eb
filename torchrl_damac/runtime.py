"""Process-wide CPU settings that make training faster.

``python -m benchmarks.update_throughput --runtime tuned default`` measures them against torch's
defaults (benchmarks/RESULTS.md, section "DAMAC update throughput and its roofline").

Both are off by default in torch and both change no result that matters:

* **Flush denormals.** Near-deterministic policies give probabilities far below 1e-38 (``exp`` of a
  very negative ``log pi``); arithmetic on denormal floats is slow on x86, and flushing them to 0
  changes nothing a loss can see.
* **Keep freed memory.** torch's CPU allocator is plain ``malloc``. glibc serves blocks of a few MB
  (one activation ``[6, 128, 1024]`` is 3 MB) with ``mmap`` and hands them back to the kernel on
  ``free``, so every such tensor of every update page-faults its memory in again (the benchmark above
  prints the page faults per second of both settings). Raising glibc's
  mmap and trim thresholds (``mallopt``) keeps freed blocks in the heap for reuse; the price is that
  the process keeps its peak heap instead of returning it to the OS.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import sys

import torch

__all__ = ["keep_freed_memory", "tune_cpu_runtime"]

# glibc's mallopt parameters (malloc.h)
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
#: largest mmap threshold glibc accepts on 64-bit (DEFAULT_MMAP_THRESHOLD_MAX)
_MMAP_THRESHOLD = 32 * 1024 * 1024
_TRIM_THRESHOLD = 1 << 30


def keep_freed_memory() -> bool:
    """Make glibc keep freed blocks up to 32 MB for reuse instead of unmapping them.

    Returns:
        ``True`` if both thresholds were set; ``False`` where there is no glibc ``mallopt``
        (macOS, Windows, musl), in which case nothing changes.
    """
    if not sys.platform.startswith("linux"):
        return False
    name = ctypes.util.find_library("c")
    if name is None:
        return False
    try:
        mallopt = ctypes.CDLL(name).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    # mallopt returns 1 on success, 0 on error
    mmap_set = bool(mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD))
    return mmap_set and bool(mallopt(_M_TRIM_THRESHOLD, _TRIM_THRESHOLD))


def tune_cpu_runtime(flush_denormal: bool = True, keep_memory: bool = True) -> dict:
    """Apply the settings above; returns ``{"flush_denormal": bool, "keep_freed_memory": bool}`` applied."""
    applied = {"flush_denormal": False, "keep_freed_memory": False}
    if flush_denormal:
        applied["flush_denormal"] = bool(torch.set_flush_denormal(True))
    if keep_memory:
        applied["keep_freed_memory"] = keep_freed_memory()
    return applied
