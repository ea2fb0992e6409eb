"""Where a run was made: the commit of the checkout the package runs from, the machine, the versions."""
import os
import subprocess
from pathlib import Path

import pytest
import torch

from torchrl_damac.train.provenance import code_commit, machine, provenance

PACKAGE = Path(__file__).resolve().parents[2] / "torchrl_damac"


def test_the_commit_is_the_checkouts_own():
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=PACKAGE, capture_output=True,
                          text=True)
    if head.returncode != 0:
        pytest.skip("not a git checkout")
    commit = code_commit()
    assert commit is not None and commit.split("+")[0] == head.stdout.strip()
    assert commit.endswith("+dirty") == bool(subprocess.run(
        ["git", "status", "--porcelain", "--untracked-files=no", "--", "."], cwd=PACKAGE, capture_output=True,
        text=True).stdout.strip())


def test_the_machine_and_versions():
    assert machine().endswith(f", {os.cpu_count()} cores")
    record = provenance("cpu")
    assert record["device"] == "cpu" and record["torch"] == torch.__version__
    assert record["machine"] == machine()
