"""A run always gets to its end: one killed between its last checkpoint and its end-of-run files is
completed by the next resume, and SIGTERM (a cluster's time limit) saves a checkpoint the resumed run
continues exactly from."""
from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time

import pytest
import torch
from test_app import TINY, compose_cfg, read_rows

from torchrl_damac.train import Trainer
from torchrl_damac.train.app import FINISHED_MARKER, resumed_config, run, to_run_config

#: a tiny run of 8 episodes (algo= named, so that the app adds no default method to the command line)
RUN = ["algo=damac", "logger=csv", *(o for o in TINY if not o.startswith("train.episodes"))]
END_FILES = ("reward_curve.png", "heatmaps.png", "rollout.gif", FINISHED_MARKER)


class Killed(Exception):
    """Stands for a kill: the process ends here."""


def _app(cwd, *overrides, timeout=300):
    return subprocess.run([sys.executable, "-m", "torchrl_damac.train", *overrides], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


def _killed_after_last_checkpoint(run_dir, monkeypatch):
    """Train RUN for 8 episodes into ``run_dir``, killed right after its final checkpoint."""
    def kill(self):
        raise Killed

    with monkeypatch.context() as patch:
        patch.setattr(Trainer, "write_figures", kill)
        with pytest.raises(Killed):
            run(to_run_config(compose_cfg([*RUN, "train.episodes=8"])), run_dir)
    assert torch.load(run_dir / "checkpoint.pt", weights_only=False)["counters"]["episodes"] == 8
    assert not any((run_dir / name).exists() for name in END_FILES)


@pytest.mark.slow  # launches the app in a subprocess
def test_resume_auto_completes_a_run_killed_after_its_last_checkpoint(tmp_path, monkeypatch):
    run_dir = tmp_path / "run"
    _killed_after_last_checkpoint(run_dir, monkeypatch)
    rows = read_rows(run_dir / "train.csv")
    out = _app(tmp_path, "resume=auto", f"hydra.run.dir={run_dir}", *RUN, "train.episodes=8")
    assert out.returncode == 0, out.stderr
    for name in END_FILES:
        assert (run_dir / name).stat().st_size > 0, (name, out.stderr)
    assert json.loads((run_dir / FINISHED_MARKER).read_text())["episodes"] == 8
    assert read_rows(run_dir / "train.csv") == rows  # nothing trained again
    again = _app(tmp_path, "resume=auto", f"hydra.run.dir={run_dir}", *RUN, "train.episodes=8")
    assert again.returncode == 0 and "is finished" in again.stderr, again.stderr


@pytest.mark.slow  # trains through the app
def test_resume_of_the_directory_completes_it_too_and_the_end_files_are_idempotent(tmp_path, monkeypatch):
    run_dir = tmp_path / "run"
    _killed_after_last_checkpoint(run_dir, monkeypatch)
    run(resumed_config(str(run_dir)), tmp_path / "unused")
    for name in END_FILES:
        assert (run_dir / name).stat().st_size > 0, name
    first = {name: (run_dir / name).read_bytes() for name in ("rollout.gif", FINISHED_MARKER)}
    for name in END_FILES:  # a second completion (e.g. killed while writing them) writes the same files
        (run_dir / name).unlink()
    cfg = resumed_config(str(run_dir))
    trainer = Trainer(dataclasses.replace(cfg, resume=None), run_dir)
    trainer.load_checkpoint(run_dir)
    trainer.finish()
    assert {name: (run_dir / name).read_bytes() for name in first} == first
    assert not list(run_dir.glob(".*partial*")), "a temporary file was left behind"


@pytest.mark.slow  # launches the app in a subprocess
def test_sigterm_saves_a_checkpoint_that_resume_continues_exactly(tmp_path):
    """SIGTERM mid-run: the run checkpoints at the end of the episodes in progress and exits 143 with one
    line; resume=auto then ends it exactly as the unbroken run (no checkpoint interval: only SIGTERM
    saves)."""
    overrides = [*(o for o in RUN if not o.startswith("train.checkpoint_every")), "train.episodes=64",
                 "train.checkpoint_every=0"]
    victim = tmp_path / "victim"
    with (tmp_path / "victim.err").open("w") as err:
        proc = subprocess.Popen([sys.executable, "-m", "torchrl_damac.train", *overrides,
                                 f"hydra.run.dir={victim}"],
                                cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=err)
        deadline = time.time() + 240
        try:
            while time.time() < deadline and proc.poll() is None:
                if (victim / "train.csv").exists() and len(read_rows(victim / "train.csv")) >= 8:
                    break
                time.sleep(0.05)
            assert proc.poll() is None, "the run ended before SIGTERM; give it more episodes"
            os.kill(proc.pid, signal.SIGTERM)
            proc.wait(timeout=120)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    stderr = (tmp_path / "victim.err").read_text()
    assert proc.returncode == 128 + signal.SIGTERM, stderr
    said = [line for line in stderr.splitlines()
            if line.startswith("damac-train: SIGTERM: stopped after episode ")]
    assert len(said) == 1 and f"resume={victim}" in said[0] and "Traceback" not in stderr, stderr
    saved = torch.load(victim / "checkpoint.pt", weights_only=False)["counters"]["episodes"]
    assert 8 <= saved < 64 and saved == len(read_rows(victim / "train.csv"))
    assert not (victim / FINISHED_MARKER).exists()

    out = _app(tmp_path, "resume=auto", f"hydra.run.dir={victim}", *overrides)
    assert out.returncode == 0, out.stderr
    unbroken = tmp_path / "unbroken"
    run(to_run_config(compose_cfg(overrides)), unbroken)
    for table in ("train.csv", "eval.csv", "eval_episodes.csv"):
        assert read_rows(victim / table) == read_rows(unbroken / table), table
    assert len(read_rows(victim / "train.csv")) == 64 and (victim / FINISHED_MARKER).exists()


def test_quick_start_checkpoints_every_100_episodes():
    cfg = to_run_config(compose_cfg(["method=damac_quick"]))
    assert cfg.train.checkpoint_every == 100
