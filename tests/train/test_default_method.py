"""The bare app trains the Quick start (``method=damac_quick``), says so first, and steps aside for any
choice."""
from __future__ import annotations

import subprocess
import sys

import pytest

from torchrl_damac.train.overrides import DEFAULT_METHOD, with_default_method


def test_no_choice_runs_the_quick_start_and_says_how_to_get_the_paper():
    overrides, message = with_default_method(["seed=3", "train.episodes=800"])
    assert overrides == [f"method={DEFAULT_METHOD}", "seed=3", "train.episodes=800"]
    assert "method=damac_quick" in message and "method=damac experiment=paper" in message
    assert with_default_method(["-m", "seed=0,1"])[0] == ["-m", "method=damac_quick", "seed=0,1"]  # a sweep


@pytest.mark.parametrize("choice", ["method=damac", "algo=maac", "experiment=paper", "resume=auto",
                                    "+method=x", "algo=maac,coma", "--help"])
def test_any_choice_turns_the_default_off(choice):
    assert with_default_method(["seed=1", choice]) == (["seed=1", choice], None)


@pytest.mark.slow  # launches the app in a subprocess
def test_the_bare_app_prints_what_it_runs_before_anything_else(tmp_path):
    # a bad key stops it right after the line (no training), and the line came first
    out = subprocess.run([sys.executable, "-m", "torchrl_damac.train", f"hydra.run.dir={tmp_path / 'run'}",
                          "train.no_such_key=1"], capture_output=True, text=True)
    assert out.returncode == 2
    assert out.stdout.splitlines()[0].startswith("damac-train: no method= given, so the Quick start")
    assert not (tmp_path / "run").exists()


@pytest.mark.slow  # launches the app in a subprocess
def test_the_added_method_composes_beside_hydras_flags(tmp_path):
    """The added override must not break Hydra's argument parsing (``--cfg job``: composes, trains
    nothing)."""
    out = subprocess.run([sys.executable, "-m", "torchrl_damac.train", "seed=1",
                          f"hydra.run.dir={tmp_path / 'r'}", "--cfg", "job"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "entropy_coeff: 0.01" in out.stdout and "beta: 2.0" in out.stdout  # the Quick start's settings
