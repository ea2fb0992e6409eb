"""The TorchRL logger's files never hold a step twice: a run restarted before its first checkpoint starts
them again, and a resumed run continues its own logger experiment."""
from __future__ import annotations

import pytest
from test_app import TINY, compose_cfg, read_rows

from torchrl_damac.train import Trainer
from torchrl_damac.train.app import auto_resumed_config, resumed_config, run, to_run_config

BASE = ["algo=damac", "logger=csv", *(o for o in TINY if not o.startswith("train.episodes")),
        "train.figures=none"]
RUN = [*BASE, "train.episodes=16"]


class Killed(Exception):
    """Stands for a kill: the process ends here."""


def _killed(self):
    raise Killed


def _scalar_steps(run_dir) -> dict[str, list[int]]:
    files = sorted((run_dir / "torchrl_logs").rglob("scalars/**/*.csv"))
    assert files, "the CSV logger wrote nothing"
    return {f.relative_to(run_dir).as_posix(): [int(line.split(",")[0])
                                                for line in f.read_text().splitlines()]
            for f in files}


@pytest.mark.slow  # trains through the app
def test_resume_auto_before_the_first_checkpoint_starts_the_logger_files_again(tmp_path, monkeypatch):
    victim = tmp_path / "victim"
    # killed at its first checkpoint (episode 8): logged 0..8, saved nothing
    with monkeypatch.context() as patch:
        patch.setattr(Trainer, "save_checkpoint", _killed)
        with pytest.raises(Killed):
            run(to_run_config(compose_cfg(RUN)), victim)
    assert not (victim / "checkpoint.pt").exists()
    assert max(max(steps) for steps in _scalar_steps(victim).values()) == 8
    cfg = auto_resumed_config(to_run_config(compose_cfg(RUN)), victim)
    assert cfg.resume is None  # no checkpoint: a fresh start in the same directory
    run(cfg, victim)
    unbroken = tmp_path / "unbroken"
    run(to_run_config(compose_cfg(RUN)), unbroken)
    steps = _scalar_steps(victim)
    for name, got in steps.items():
        assert got == sorted(set(got)), f"{name}: duplicated steps {got}"
    assert steps == _scalar_steps(unbroken)
    assert read_rows(victim / "train.csv") == read_rows(unbroken / "train.csv")


@pytest.mark.slow  # trains through the app
def test_a_resumed_run_keeps_its_logger_experiment(tmp_path):
    """The resumed run logs into the experiment folder the run already has, even one whose name today's
    settings would not give (e.g. a run of an older version), and no second folder appears."""
    run_dir = tmp_path / "run"
    run(to_run_config(compose_cfg([*BASE, "train.episodes=8"])), run_dir)
    (experiment,) = [p for p in (run_dir / "torchrl_logs").iterdir() if p.is_dir()]
    experiment.rename(run_dir / "torchrl_logs" / "named_by_an_older_version")
    run(resumed_config(str(run_dir), ["train.episodes=16"]), tmp_path / "unused")
    assert [p.name for p in (run_dir / "torchrl_logs").iterdir()] == ["named_by_an_older_version"]
    steps = _scalar_steps(run_dir)
    assert steps["torchrl_logs/named_by_an_older_version/scalars/train/return.csv"] == list(range(1, 17))


@pytest.mark.parametrize("override", ["seed=1", "algo.beta=0.5"])
def test_resume_refuses_a_change_of_what_names_the_logger_experiment(tmp_path, override):
    run_dir = tmp_path / "run"
    run(to_run_config(compose_cfg([*BASE, "train.episodes=4"])), run_dir)
    key = override.split("=")[0]
    with pytest.raises(ValueError, match=rf"^config {key}=.* is not allowed on resume: the run has "):
        resumed_config(str(run_dir), [override, "train.episodes=8"])
    assert len([p for p in (run_dir / "torchrl_logs").iterdir()]) == 1
