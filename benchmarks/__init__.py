"""The benchmarks of torchrl_damac, run as modules from the repository root (``python -m benchmarks.<name>``).

The permanent surface: ``env_throughput`` and ``update_throughput`` (with ``maac_reference_harness``, the
MAAC reference timed in a child process, and ``_vmas_peer``, VMAS's side of the env comparison), ``reproduce``
(the paper's tables and figures), ``keep_runs`` and ``runs_table`` (kept runs and their table), ``timing``
(the one timing helper) and the shell launchers ``decisive_experiments.sh`` and ``gpu_check.sh``. One-off
investigations live in :mod:`benchmarks.ad_hoc`. ``reproduce``, ``keep_runs`` and ``runs_table`` import
nothing from this package, so ``python benchmarks/reproduce.py`` (and the other two) also run as scripts.

This module imports the standard library only: the MAAC reference harness runs in a child process that must
not import ``torchrl_damac``.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

#: the repository root, where ``python -m benchmarks.<name>`` finds this package
REPO_ROOT = Path(__file__).resolve().parent.parent


def run_module(module: str, *args: str) -> str:
    """Stdout of ``python -m module args`` in a fresh process started in the repository root (so that the
    ``benchmarks`` package is found whatever the caller's working directory); raises on a non-zero exit."""
    command = [sys.executable, "-m", module, *map(str, args)]
    return subprocess.run(command, check=True, capture_output=True, text=True, cwd=REPO_ROOT).stdout
