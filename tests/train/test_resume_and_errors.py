"""Resume without duplicated logger steps, clear one-line errors that leave nothing behind, and the
shipped configs (open_room) that must run as they are."""
from __future__ import annotations

import dataclasses
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from test_app import TINY, compose_cfg, read_rows

from torchrl_damac.train import Trainer
from torchrl_damac.train.app import run, to_run_config
from torchrl_damac.train.resume import resumed_config

QUIET = ["train.progress=false", "train.eval_every=4", "train.checkpoint_every=4"]


class RecordingLogger:
    """A TorchRL-style logger that remembers every (name, step) it receives."""

    def __init__(self):
        self.steps = []

    def log_scalar(self, name, value, step=None):
        self.steps.append((name, step))


def _crash_after_checkpoint(tmp_path, logger_overrides):
    """A run that checkpointed at episode 8, then logged episodes 9..12 and died: returns its dir."""
    overrides = [o for o in TINY if not o.startswith(("train.episodes", "train.checkpoint_every"))]
    overrides += ["train.checkpoint_every=8", *logger_overrides]
    victim = tmp_path / "victim"
    run(to_run_config(compose_cfg(overrides + ["train.episodes=8"])), victim)
    shutil.copy(victim / "checkpoint.pt", tmp_path / "checkpoint_at_8.pt")
    run(resumed_config(str(victim), ["train.episodes=12"]), tmp_path / "unused")
    shutil.copy(tmp_path / "checkpoint_at_8.pt", victim / "checkpoint.pt")  # the crash: back to episode 8
    return victim, overrides


def _scalar_steps(run_dir: Path) -> dict[str, list[int]]:
    files = sorted((run_dir / "torchrl_logs").rglob("scalars/**/*.csv"))
    assert files, "the CSV logger wrote nothing"
    return {f.relative_to(run_dir).as_posix(): [int(line.split(",")[0])
                                                for line in f.read_text().splitlines()]
            for f in files}


@pytest.mark.slow  # trains through the app
def test_csv_logger_continues_without_duplicated_steps(tmp_path):
    victim, overrides = _crash_after_checkpoint(tmp_path, ["logger=csv"])
    assert max(max(steps) for steps in _scalar_steps(victim).values()) == 12  # logged past the checkpoint
    run(resumed_config(str(victim), ["train.episodes=16"]), tmp_path / "unused")
    unbroken = tmp_path / "unbroken"
    run(to_run_config(compose_cfg(overrides + ["train.episodes=16"])), unbroken)
    steps = _scalar_steps(victim)
    for name, got in steps.items():
        assert got == sorted(set(got)), f"{name}: duplicated or unordered steps {got}"
    assert steps == _scalar_steps(unbroken)
    assert read_rows(victim / "train.csv") == read_rows(unbroken / "train.csv")


@pytest.mark.slow  # trains through the app
def test_other_loggers_get_nothing_they_already_hold(tmp_path):
    victim, _ = _crash_after_checkpoint(tmp_path, ["logger=none"])
    cfg = resumed_config(str(victim), ["train.episodes=16"])
    logger = RecordingLogger()
    trainer = Trainer(dataclasses.replace(cfg, resume=None), victim, logger=logger)
    trainer.load_checkpoint(victim)
    trainer.train()
    train_steps = sorted({step for name, step in logger.steps if name.startswith("train/")})
    assert train_steps == [13, 14, 15, 16]  # 9..12 reached the logger before the crash
    assert [int(r["episode"]) for r in read_rows(victim / "train.csv")] == list(range(1, 17))


@pytest.mark.slow  # trains through the app
def test_resume_errors_name_the_problem(tmp_path, capsys):
    with pytest.raises(ValueError, match="resume='outputs/nope': no such run directory"):
        resumed_config("outputs/nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="holds no config.yaml"):
        resumed_config(str(tmp_path / "empty"))
    finished = tmp_path / "finished"
    run(to_run_config(compose_cfg(TINY + QUIET + ["train.episodes=4", "logger=none"])), finished)
    with pytest.raises(ValueError, match="'env=bottleneck' selects another env config"):
        resumed_config(str(finished), ["env=bottleneck"])
    capsys.readouterr()
    rows = read_rows(finished / "train.csv")
    assert run(resumed_config(str(finished)), tmp_path / "unused") == {}
    err = capsys.readouterr().err
    assert "is finished (4 episodes, train.episodes=4)" in err and "train.episodes=8" in err
    assert read_rows(finished / "train.csv") == rows


#: a run committed before the maps' conf/env/<name>.yaml files gave way to entries of the maps folder
COMMITTED = (Path(__file__).resolve().parents[2] / "benchmarks" / "results" / "reproduction" / "runs" / "main"
             / "bottleneck" / "damac_beta1.0" / "seed0")


def test_a_run_directory_of_before_the_map_entries_still_resumes(tmp_path):
    """Its ``config.yaml`` (``env: name: bottleneck``) loads as the config ``env=bottleneck`` composes today,
    and a resume of it, finished, says so."""
    from torchrl_damac.train.resume import resume_status

    for name in ("config.yaml", "finished.json"):
        shutil.copy(COMMITTED / name, tmp_path / name)
    cfg = resumed_config(str(tmp_path))
    assert cfg.env == to_run_config(compose_cfg(["env=bottleneck", "algo=damac", "experiment=paper"])).env
    assert resume_status(cfg).startswith(f"the run at {tmp_path} is finished")
    assert resumed_config(str(tmp_path), ["train.episodes=20000"]).train.episodes == 20000  # to extend it


def _app(tmp_path, *overrides):
    return subprocess.run([sys.executable, "-m", "torchrl_damac.train", *overrides], cwd=tmp_path,
                          capture_output=True, text=True, timeout=240)


@pytest.mark.slow  # launches the app in a subprocess
@pytest.mark.parametrize("override, message", [
    ("train.steps_per_batch=7", "damac-train: config train.steps_per_batch=7 is not allowed: it must divide "
                                "the episode length 200"),
    ("train.no_such_key=1", "damac-train: config key train.no_such_key does not exist; train has"),
    ("env=maze", "damac-train: env=maze is not allowed: known env configs are"),
    ("algo.beta=-1", "damac-train: config algo.beta=-1.0 is not allowed"),
    ("train.episodes=abc", "damac-train: config train.episodes=abc is not allowed: must be an integer"),
])
def test_bad_values_print_one_line_and_write_nothing(tmp_path, override, message):
    out = _app(tmp_path, override)
    assert out.returncode == 2, out.stderr
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(message), out.stderr
    assert not (tmp_path / "outputs").exists(), list((tmp_path / "outputs").rglob("*"))


@pytest.mark.slow  # launches the app in a subprocess
def test_resume_of_a_run_with_a_group_override_is_one_line(tmp_path):
    finished = tmp_path / "finished"
    run(to_run_config(compose_cfg(TINY + QUIET + ["train.episodes=4", "logger=none"])), finished)
    out = _app(tmp_path, f"resume={finished}", "env=bottleneck")
    assert out.returncode == 2 and out.stderr.strip().count("\n") == 0, out.stderr
    assert "selects another env config" in out.stderr
    out = _app(tmp_path, f"resume={finished}")
    assert out.returncode == 0 and "is finished" in out.stderr
    assert not (tmp_path / "outputs").exists()


@pytest.mark.slow  # trains through the app
def test_open_room_runs_with_the_shipped_configs(tmp_path):
    cfg = to_run_config(compose_cfg(["env=open_room", "train.episodes=16", "logger=none", *QUIET]))
    assert cfg.train.steps_per_batch is None and cfg.steps_per_batch(25) == 5
    run(cfg, tmp_path)
    assert len(read_rows(tmp_path / "train.csv")) == 16


def test_steps_per_batch_default_is_the_largest_divisor_up_to_ten():
    cfg = to_run_config(compose_cfg([]))
    assert [cfg.steps_per_batch(m) for m in (200, 400, 25, 100, 7, 36)] == [10, 10, 5, 10, 7, 9]
