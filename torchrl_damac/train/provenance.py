"""Where a run was made: the code's commit, the machine and the library versions, for ``finished.json``
and the manifest of committed runs (``benchmarks/manifest.py``)."""
from __future__ import annotations

import os
import platform
import subprocess
from functools import lru_cache
from pathlib import Path

__all__ = ["code_commit", "machine", "provenance"]


@lru_cache(maxsize=1)
def code_commit() -> str | None:
    """The short commit of the git checkout the package runs from (with ``+dirty`` where its tracked files
    differ from it), or None for an installed copy outside git."""
    package = Path(__file__).resolve().parents[1]
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=package, capture_output=True,
                                text=True, timeout=10)
        if commit.returncode != 0:
            return None
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", "."],
                               cwd=package, capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return commit.stdout.strip() + ("+dirty" if dirty else "")


@lru_cache(maxsize=1)
def machine() -> str:
    """``"<CPU model>, <n> cores"`` (the model from /proc/cpuinfo where there is one, else the platform's)."""
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} cores"


def provenance(device: str = "cpu") -> dict[str, str | None]:
    """``{"commit", "machine", "device", "torch", "torchrl"}`` of this process."""
    import torch
    import torchrl

    return {"commit": code_commit(), "machine": machine(), "device": device, "torch": torch.__version__,
            "torchrl": torchrl.__version__}
