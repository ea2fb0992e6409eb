"""After training, the loop's side: ``policy.pt`` at the end of every run (per seed side by side), snapshots
(``train.keep_checkpoints``, ``train.keep_best``) and resuming from them into a new run directory,
evaluation videos to the logger, TensorBoard / MLflow through TorchRL's ``get_logger``, and callbacks."""
from __future__ import annotations

import csv
import dataclasses
import hashlib
import json
import subprocess
import sys

import pytest
import torch

from torchrl_damac.train import Trainer
from torchrl_damac.train.app import run, to_run_config
from torchrl_damac.train.callbacks import Callback
from torchrl_damac.train.config import check_runnable
from torchrl_damac.train.policy import load_policy, make_run_env, run_config
from torchrl_damac.train.resume import resumed_config

from test_app import TINY, compose_cfg, read_rows
from test_policy_and_eval import _greedy_return, _last_eval_row
from test_update_order import tiny_trainer

QUIET = ["logger=none", "train.figures=none", "method=damac_ent"]


def _train(run_dir, *extra):
    run(to_run_config(compose_cfg([*TINY, *QUIET, *extra])), run_dir)
    return run_dir


def _replays_last_evaluation(policy_file, run_dir):
    cfg = run_config(run_dir)
    env = make_run_env(run_dir, num_envs=cfg.train.eval_episodes)
    steps = env.base_env.scenario.max_steps
    replay = _greedy_return(load_policy(policy_file), env, steps, cfg.train.eval_seed)
    assert replay == pytest.approx(float(_last_eval_row(run_dir)["return"]), rel=1e-5, abs=1e-4)


def _hashes(run_dir) -> dict:
    return {p.relative_to(run_dir).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(run_dir.rglob("*")) if p.is_file()}


# ------------------------------------------------------------------------------------------ policy.pt
def test_policy_file_replays_the_last_evaluation(tmp_path):
    run_dir = _train(tmp_path / "run")
    _replays_last_evaluation(run_dir / "policy.pt", run_dir)


def test_each_seed_side_by_side_gets_its_own_policy_file(tmp_path):
    run_dir = _train(tmp_path / "pair", "train.num_seeds=2", "seed=3")
    assert not (run_dir / "policy.pt").exists()  # the run directory's checkpoint.pt holds both seeds
    for seed in (3, 4):
        _replays_last_evaluation(run_dir / f"seed{seed}" / "policy.pt", run_dir / f"seed{seed}")
    one, other = (torch.load(run_dir / f"seed{k}" / "policy.pt")["actor"] for k in (3, 4))
    assert any(not torch.equal(one[k], other[k]) for k in one)


def test_a_run_killed_after_its_last_checkpoint_writes_its_policy_file_on_resume(tmp_path, monkeypatch):
    class Killed(Exception):
        pass

    def kill(self):
        raise Killed

    run_dir = tmp_path / "run"
    with monkeypatch.context() as patch:
        patch.setattr(Trainer, "write_figures", kill)
        with pytest.raises(Killed):
            _train(run_dir)
    assert not (run_dir / "policy.pt").exists()
    run(resumed_config(str(run_dir)), tmp_path / "unused")
    _replays_last_evaluation(run_dir / "policy.pt", run_dir)


# ------------------------------------------------------------------------------------------ snapshots
def test_snapshots_are_kept_as_asked_and_hold_no_buffer(tmp_path):
    run_dir = _train(tmp_path / "run", "train.checkpoint_every=4", "train.keep_checkpoints=2")
    names = sorted(p.name for p in (run_dir / "checkpoints").iterdir())
    assert names == ["episode_0000012.pt", "episode_0000016.pt"]
    snapshot = torch.load(run_dir / "checkpoints" / "episode_0000012.pt", weights_only=False)
    latest = torch.load(run_dir / "checkpoint.pt", weights_only=False)
    assert snapshot["buffer"] is None and latest["buffer"] is not None
    assert snapshot["counters"]["episodes"] == 12 and latest["counters"]["episodes"] == 16
    size = (run_dir / "checkpoints" / "episode_0000016.pt").stat().st_size
    assert size < (run_dir / "checkpoint.pt").stat().st_size
    # a snapshot's policy is the run's at that episode: the last one's replays the last evaluation
    _replays_last_evaluation(run_dir / "checkpoints" / "episode_0000016.pt", run_dir)


def test_best_snapshot_follows_the_best_evaluation(tmp_path):
    run_dir = _train(tmp_path / "run", "train.eval_every=4", "train.keep_best=true")
    rows = [r for r in read_rows(run_dir / "eval.csv") if int(r["episode"]) > 0]
    best = max(rows, key=lambda r: float(r["return"]))  # the first of equal returns: only a better one wins
    info = json.loads((run_dir / "checkpoints" / "best.json").read_text())
    assert info["episode"] == int(best["episode"]) and info["return"] == float(best["return"])
    state = torch.load(run_dir / "checkpoints" / "best.pt", weights_only=False)
    assert state["counters"]["episodes"] == info["episode"] and state["buffer"] is None
    cfg = run_config(run_dir)  # the best policy replays its evaluation
    env = make_run_env(run_dir, num_envs=cfg.train.eval_episodes)
    replay = _greedy_return(load_policy(run_dir / "checkpoints" / "best_policy.pt"), env,
                            env.base_env.scenario.max_steps, cfg.train.eval_seed)
    assert replay == pytest.approx(info["return"], rel=1e-5, abs=1e-4)


def test_resume_from_a_snapshot_continues_into_a_new_directory(tmp_path, capsys):
    source = _train(tmp_path / "source", "train.checkpoint_every=4", "train.keep_checkpoints=-1")
    before = _hashes(source)
    snapshot = source / "checkpoints" / "episode_0000008.pt"
    cfg = resumed_config(str(snapshot))
    with pytest.raises(ValueError, match=r"a snapshot continues into a new run directory.*resume="):
        run(cfg, source)  # in place: its later episodes would be lost
    new = tmp_path / "new"
    run(cfg, new)
    err = capsys.readouterr().err
    assert "the replay buffer starts empty" in err and "is left as it is" in err
    assert _hashes(source) == before
    for table in ("train.csv", "eval.csv", "eval_episodes.csv"):
        old_rows, new_rows = read_rows(source / table), read_rows(new / table)
        upto8 = [r for r in old_rows if int(r["episode"]) <= 8]
        assert [r for r in new_rows if int(r["episode"]) <= 8] == upto8
        assert max(int(r["episode"]) for r in new_rows) == 16
    assert len(read_rows(new / "train.csv")) == 16
    assert json.loads((new / "resumed_from.json").read_text())["episode"] == 8
    assert all((new / name).exists() for name in ("config.yaml", "policy.pt", "finished.json"))


def test_resume_from_checkpoint_pt_stays_exact_with_snapshots_on(tmp_path):
    keep = ["train.checkpoint_every=4", "train.keep_checkpoints=-1", "train.keep_best=true"]
    unbroken = _train(tmp_path / "unbroken", *keep)
    broken = _train(tmp_path / "broken", *keep, "train.episodes=8")
    run(resumed_config(str(broken), ["train.episodes=16"]), tmp_path / "unused")
    for table in ("train.csv", "eval.csv", "eval_episodes.csv"):
        assert read_rows(broken / table) == read_rows(unbroken / table), table
    assert (json.loads((broken / "checkpoints" / "best.json").read_text())
            == json.loads((unbroken / "checkpoints" / "best.json").read_text()))


# ------------------------------------------------------------------------------------ videos, loggers
def test_log_video_sends_each_evaluation_to_the_logger(tmp_path):
    run_dir = tmp_path / "run"
    run(to_run_config(compose_cfg([*TINY, "train.figures=none", "method=damac_ent", "logger=csv",
                                   "train.log_video=true"])), run_dir)
    videos = sorted((run_dir / "torchrl_logs").rglob("videos/eval/rollout_*.pt"))
    assert sorted(int(p.stem.split("_")[1]) for p in videos) == [0, 8, 16]
    video = torch.load(videos[0])
    assert video.dtype == torch.uint8 and video.ndim == 5 and video.shape[:3] == (1, 21, 3)


def test_tensorboard_writes_event_files(tmp_path):
    pytest.importorskip("tensorboard")
    run_dir = tmp_path / "run"
    run(to_run_config(compose_cfg([*TINY, "train.figures=none", "method=damac_ent", "logger=tensorboard"])),
        run_dir)
    events = list((run_dir / "torchrl_logs").rglob("events.out.tfevents.*"))
    assert events and events[0].stat().st_size > 0
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(events[0].parent))
    acc.Reload()
    assert [e.step for e in acc.Scalars("eval/return")] == [0, 8, 16]


@pytest.mark.parametrize("backend", ["tensorboard", "mlflow"])
def test_a_missing_logger_package_names_the_extra(backend, monkeypatch):
    monkeypatch.setitem(sys.modules, backend, None)  # the import fails as where it is not installed
    cfg = to_run_config(compose_cfg([*TINY, f"logger={backend}"]))
    extra = rf'pip install "torchrl_damac\[{backend}\]"'
    with pytest.raises(ValueError, match=rf"needs the {backend} package.*{extra}"):
        check_runnable(cfg)


@pytest.mark.slow  # launches the app
def test_the_app_refuses_a_missing_logger_and_a_bad_callback_in_one_line(tmp_path):
    for override, message in [
        ("logger=mlflow", 'damac-train: config logger.backend=\'mlflow\' needs the mlflow package, which is '
                          'not installed: pip install "torchrl_damac[mlflow]"'),
        ("train.callbacks=[no_such_pkg.Cb]", "damac-train: config train.callbacks entry 'no_such_pkg.Cb': "
                                            "module 'no_such_pkg' cannot be imported"),
    ]:
        if override == "logger=mlflow" and _installed("mlflow"):
            continue
        out = subprocess.run([sys.executable, "-m", "torchrl_damac.train", *TINY, override,
                              f"hydra.run.dir={tmp_path / 'run'}"], cwd=tmp_path, capture_output=True,
                             text=True, timeout=300)
        lines = out.stderr.strip().splitlines()
        assert out.returncode == 2 and len(lines) == 1 and lines[0].startswith(message), out.stderr
        assert not (tmp_path / "run").exists()


def _installed(module):
    import importlib.util

    return importlib.util.find_spec(module) is not None


@pytest.mark.parametrize("override, message", [
    ("train.keep_checkpoints=-2", "train.keep_checkpoints=-2 is not allowed"),
    ("logger.backend=neptune", "logger.backend='neptune' is not allowed: csv, wandb, tensorboard, mlflow"),
    ("train.callbacks=[nodots]", "train.callbacks='nodots' is not allowed: dotted paths"),
])
def test_bad_values_of_the_new_keys_fail_in_one_line(override, message):
    with pytest.raises(ValueError, match=message.replace("[", r"\[")):
        to_run_config(compose_cfg([*TINY, override]))


def test_keep_best_is_refused_with_seeds_side_by_side():
    with pytest.raises(ValueError, match=r"train.keep_best=True is not allowed: with train.num_seeds=2"):
        to_run_config(compose_cfg([*TINY, "method=damac_ent", "train.num_seeds=2", "train.keep_best=true"]))


# ------------------------------------------------------------------------------------------ callbacks
class Recorder(Callback):
    """Records the hooks in order; adds a train metric (mean distance to goal) and an eval metric."""

    def __init__(self):
        self.calls = []

    def on_batch_collected(self, trainer, batch):
        self.calls.append("batch")
        distance = (batch["next", "agents", "position"] - batch["agents", "goal"]).norm(dim=-1).mean()
        return {"goal_distance": distance}

    def on_update(self, trainer, metrics):
        self.calls.append(("update", len(metrics)))

    def on_evaluation_end(self, trainer, metrics):
        self.calls.append(("eval", metrics["episode"]))
        trainer.log_extra({"eval_extra": metrics["return"] * 2})

    def on_train_end(self, trainer, result):
        self.calls.append(("end", result["episode"]))


def test_callbacks_fire_in_order_and_their_metrics_land_in_the_tables_and_logger(tmp_path):
    from torchrl.record.loggers import CSVLogger

    cfg = tiny_trainer(tmp_path / "probe").cfg
    cfg = dataclasses.replace(cfg, train=dataclasses.replace(
        cfg.train, episodes=8, eval_every=4, eval_episodes=2, steps_per_update=20, figures="none"))
    logger = CSVLogger(exp_name="x", log_dir=str(tmp_path / "logs"))
    recorder = Recorder()
    trainer = Trainer(cfg, tmp_path / "run", logger=logger, callbacks=[recorder])
    trainer.train()
    # 8 episodes of 20 steps in 4 rollouts, batches of 10 steps: 4 batches; evaluations at 0, 4 and 8
    batches = [i for i, c in enumerate(recorder.calls) if c == "batch"]
    assert len(batches) == 4
    updates = [c for c in recorder.calls if isinstance(c, tuple) and c[0] == "update"]
    assert 1 <= len(updates) <= 4 and sum(n for _, n in updates) == trainer.counters["updates"]
    assert [c for c in recorder.calls if isinstance(c, tuple) and c[0] == "eval"] == [
        ("eval", 0), ("eval", 4), ("eval", 8)]
    assert recorder.calls[0] == ("eval", 0) and recorder.calls[-1] == ("end", 8)
    for i, c in enumerate(recorder.calls[:-1]):  # every update follows its batch
        if isinstance(c, tuple) and c[0] == "update":
            assert recorder.calls[i - 1] == "batch"
    with (tmp_path / "run" / "train.csv").open() as f:
        train = list(csv.DictReader(f))
    assert len(train) == 8 and all(float(r["goal_distance"]) > 0 for r in train)
    with (tmp_path / "run" / "eval.csv").open() as f:
        evals = list(csv.DictReader(f))
    assert [float(r["eval_extra"]) for r in evals] == pytest.approx([2 * float(r["return"]) for r in evals])
    scalars = tmp_path / "logs" / "x" / "scalars"
    assert (scalars / "train" / "goal_distance.csv").exists()
    assert (scalars / "eval" / "eval_extra.csv").exists()


def test_callbacks_from_the_config_by_dotted_path(tmp_path):
    cfg = tiny_trainer(tmp_path / "probe").cfg
    cfg = dataclasses.replace(cfg, train=dataclasses.replace(
        cfg.train, callbacks=["test_after_training.Recorder"], figures="none", eval_episodes=2))
    trainer = Trainer(cfg, tmp_path / "run")
    assert isinstance(trainer.callbacks[0], Recorder)
    bad = dataclasses.replace(cfg, train=dataclasses.replace(cfg.train,
                                                             callbacks=["test_after_training.Nope"]))
    with pytest.raises(ValueError, match=r"entry 'test_after_training.Nope': module 'test_after_training' "
                                         r"has no 'Nope'"):
        check_runnable(bad)


def test_a_default_run_has_no_new_files_but_the_policy(tmp_path):
    run_dir = _train(tmp_path / "run")
    assert not (run_dir / "checkpoints").exists() and (run_dir / "policy.pt").exists()
    assert "goal_distance" not in (run_dir / "train.csv").read_text().splitlines()[0]
