"""The training app end to end: composition, validation, artifacts, exact resume, kill -9, wandb offline."""
from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_module
from hydra.errors import ConfigCompositionException

from torchrl_damac.train import RunConfig, Trainer
from torchrl_damac.train.app import run, to_run_config
from torchrl_damac.train.config import register_configs
from torchrl_damac.train.resume import resumed_config

TINY = [
    "train.episodes=16", "train.eval_every=8", "train.checkpoint_every=8", "train.batch_size=64",
    "train.buffer_size=5000", "train.eval_episodes=2", "train.progress=false", "env.num_envs=4",
    "env.max_steps=20", "train.steps_per_batch=10", "train.steps_per_update=20",
]


def compose_cfg(overrides):
    register_configs()
    with initialize_config_module(config_module="torchrl_damac.conf", version_base="1.3"):
        return compose(config_name="config", overrides=overrides)


def kill_9_after_first_checkpoint(overrides, run_dir: Path, table: Path, rows: int = 8, timeout: float = 240):
    """Start the app in ``run_dir`` and SIGKILL it once ``checkpoint.pt`` exists and ``table`` has ``rows``
    rows."""
    proc = subprocess.Popen([sys.executable, "-m", "torchrl_damac.train", *overrides,
                             f"hydra.run.dir={run_dir}"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + timeout
    try:
        while time.time() < deadline and proc.poll() is None:
            if (run_dir / "checkpoint.pt").exists() and table.exists() and len(read_rows(table)) >= rows:
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the run finished before it could be killed; give it more episodes"
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()


def read_rows(path: Path, drop=("wall_time",)):
    with path.open() as f:
        rows = list(csv.DictReader(f))
    return [{k: v for k, v in r.items() if k not in drop} for r in rows]


def test_user_overrides_compose_into_a_typed_config():
    cfg = to_run_config(compose_cfg(["env=crossing_corridor", "algo=damac", "algo.beta=0", "seed=3",
                                     "train.episodes=200", "logger=csv"]))
    assert isinstance(cfg, RunConfig)
    assert (cfg.env.name, cfg.algo.beta, cfg.seed, cfg.train.episodes, cfg.logger.backend) == (
        "crossing_corridor", 0.0, 3, 200, "csv")


def test_paper_preset_matches_section_v_a():
    cfg = to_run_config(compose_cfg(["experiment=paper"]))
    t, a = cfg.train, cfg.algo
    assert (cfg.env.num_envs, t.buffer_size, t.batch_size, t.steps_per_update, t.updates_per_cycle) == (
        8, 1_000_000, 1024, 100, 4)
    assert (a.lr_actor, a.lr_critic, a.tau, a.gamma, a.beta, t.episodes) == (
        1e-3, 1e-3, 1e-3, 0.99, 1.0, 10_000)


#: a choice of each group's entries: a map's (ConfigStore), custom.yaml, an algorithm's and a logger's yaml
GROUPS = [[], ["env=open_room"], ["env=custom"], ["algo=maac"], ["logger=wandb"]]


@pytest.mark.parametrize("group", GROUPS)
def test_unknown_config_key_is_rejected(group):
    """Every group's schema refuses a key it does not have."""
    for key in ("env", "algo", "train", "logger"):
        with pytest.raises(ConfigCompositionException, match=f"{key}.no_such_key"):
            compose_cfg([*group, f"{key}.no_such_key=1"])


@pytest.mark.parametrize("group", GROUPS)
def test_a_value_of_the_wrong_type_is_rejected(group):
    for override, cause in [("env.num_envs=abc", "could not be converted to Integer"),
                            ("env.routes=3", "is not a ListConfig"),
                            ("algo.beta=abc", "could not be converted to Float"),
                            ("train.episodes=1.5", "could not be converted to Integer"),
                            ("logger.offline=maybe", "is not a valid bool")]:
        with pytest.raises(ConfigCompositionException, match=f"override {override}") as err:
            compose_cfg([*group, override])
        assert cause in str(err.value.__cause__)


def test_unknown_scenario_or_algorithm_lists_the_known_ones():
    with pytest.raises(ConfigCompositionException, match="bottleneck"):
        compose_cfg(["env=maze"])
    with pytest.raises(ConfigCompositionException, match="damac"):
        compose_cfg(["algo=ppo"])


@pytest.mark.parametrize("override, message", [
    ("algo.beta=-1", "algo.beta=-1.0"),
    ("train.batch_size=2048", "train.batch_size=2048"),
    ("train.episodes=0", "train.episodes=0"),
    ("device=cuda:7", "device='cuda:7'"),
    ("env.name=maze", "known scenarios are"),
    ("env.lambda_floor=1.5", "env.lambda_floor=1.5"),
    ("train.figures=some", "train.figures='some' is not allowed: all or rollout or none"),
])
def test_bad_values_fail_before_training(override, message):
    overrides = ["train.buffer_size=1024"] if "batch_size" in override else []
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        to_run_config(compose_cfg(overrides + [override]))


@pytest.mark.slow  # trains through the app
def test_app_end_to_end_writes_every_artifact(tmp_path):
    cfg = to_run_config(compose_cfg(TINY))
    result = run(cfg, tmp_path)
    for name in ("train.csv", "eval.csv", "reward_curve.png", "heatmaps.png", "rollout.gif", "checkpoint.pt",
                 "config.yaml"):
        assert (tmp_path / name).stat().st_size > 0, name
    assert list((tmp_path / "torchrl_logs").rglob("*.csv")), "TorchRL CSVLogger wrote nothing"
    train = read_rows(tmp_path / "train.csv")
    assert len(train) == 16 and train[-1]["episode"] == "16"
    assert int(train[-1]["updates"]) > 0
    evals = read_rows(tmp_path / "eval.csv")
    assert [r["episode"] for r in evals] == ["0", "8", "16"]
    assert set(result) >= {"return", "success", "collisions"}


@pytest.mark.slow  # trains through the app
def test_train_figures_chooses_which_figures_a_run_writes_and_redraw_writes_them_all(tmp_path):
    from torchrl_damac.train.figures import redraw

    tiny = [o for o in TINY if not o.startswith("train.episodes")] + ["train.episodes=8", "logger=none"]
    for which, written in (("rollout", {"rollout.gif"}), ("none", set())):
        run(to_run_config(compose_cfg(tiny + [f"train.figures={which}"])), tmp_path / which)
        assert {p.name for p in (tmp_path / which).iterdir()
                if p.suffix in (".png", ".gif")} == written, which
        assert ((tmp_path / which / "train.csv").exists()
                and list((tmp_path / which / "trajectories").glob("*.npy")))
    redraw(tmp_path / "none")
    assert {p.name for p in (tmp_path / "none").iterdir() if p.suffix in (".png", ".gif")} == {
        "reward_curve.png", "heatmaps.png", "rollout.gif"}


@pytest.mark.slow  # trains through the app
def test_resume_equals_unbroken_run(tmp_path):
    base = to_run_config(compose_cfg(TINY))
    run(base, tmp_path / "unbroken")
    half = to_run_config(compose_cfg(TINY + ["train.episodes=8"]))
    run(half, tmp_path / "broken")
    assert len(read_rows(tmp_path / "broken" / "train.csv")) == 8
    resumed = resumed_config(str(tmp_path / "broken"), ["train.episodes=16"])
    run(resumed, tmp_path / "unused")
    for table in ("train.csv", "eval.csv"):
        assert read_rows(tmp_path / "broken" / table) == read_rows(tmp_path / "unbroken" / table), table


@pytest.mark.slow  # launches the app in a subprocess
def test_kill_9_loses_at_most_one_checkpoint_interval(tmp_path):
    """Kill the app with SIGKILL after its first checkpoint; the resumed run ends as the unbroken one."""
    overrides = [o for o in TINY if not o.startswith(("train.episodes", "train.checkpoint_every"))]
    # algo=damac: the app's bare default (the Quick start) would otherwise differ from compose_cfg's
    overrides += ["algo=damac", "train.episodes=24", "train.checkpoint_every=4", "logger=csv"]
    unbroken = tmp_path / "unbroken"
    run(to_run_config(compose_cfg(overrides)), unbroken)

    victim = tmp_path / "victim"
    kill_9_after_first_checkpoint(overrides, victim, victim / "train.csv")
    done_before_kill = len(read_rows(victim / "train.csv"))
    assert done_before_kill < 24
    subprocess.run([sys.executable, "-m", "torchrl_damac.train", f"resume={victim}",
                    f"hydra.run.dir={tmp_path / 'resume_hydra'}"], check=True, stdout=subprocess.DEVNULL)
    assert read_rows(victim / "train.csv") == read_rows(unbroken / "train.csv")
    assert read_rows(victim / "eval.csv") == read_rows(unbroken / "eval.csv")
    # the TorchRL logger's files hold every step once, as the unbroken run's do
    logged = {f.relative_to(victim).as_posix(): [line.split(",")[0] for line in f.read_text().splitlines()]
              for f in (victim / "torchrl_logs").rglob("*.csv")}
    assert logged and logged == {f.relative_to(unbroken).as_posix(): [line.split(",")[0] for line in
                                 f.read_text().splitlines()]
                                 for f in (unbroken / "torchrl_logs").rglob("*.csv")}


@pytest.mark.slow  # trains through the app
def test_wandb_logger_works_offline(tmp_path, monkeypatch):
    monkeypatch.setenv("WANDB_DIR", str(tmp_path))
    monkeypatch.setenv("WANDB_SILENT", "true")
    cfg = to_run_config(compose_cfg(TINY + ["logger=wandb", "train.episodes=8"]))
    run(cfg, tmp_path / "run")
    offline_runs = list((tmp_path / "run").rglob("offline-run-*"))
    assert offline_runs, "no offline wandb run directory was written"


def test_lambda_options_reach_the_transform_and_the_loss():
    from torchrl_damac.algorithms import build_algorithm
    from torchrl_damac.train.builders import build_env

    cfg = to_run_config(compose_cfg(TINY + ["env.lambda_floor=0.0", "algo.lambda_in_actor=false"]))
    env = build_env(cfg, 2, seed=0)
    lam = env.reset()["agents", "lambda"]
    assert env.transform.field.floor == 0.0 and float(lam.min()) >= 0.0
    assert build_algorithm(cfg.algo, 3, 18, 5).loss.lambda_in_actor is False


@pytest.mark.slow  # trains through the app
def test_trainer_needs_no_hydra(tmp_path):
    cfg = to_run_config(compose_cfg(TINY + ["train.episodes=4", "train.eval_every=0",
                                            "train.checkpoint_every=0"]))
    trainer = Trainer(cfg, tmp_path)
    trainer.train()
    assert len(read_rows(tmp_path / "train.csv")) == 4


@pytest.mark.slow  # trains through the app
def test_normalised_rewards_are_maac_buffer_statistics(tmp_path):
    """With algo.normalise_rewards the loss sees (r_i - mean_i) / std_i over the whole buffer (numpy's
    std, ddof 0), the buffer keeps raw rewards, and lambda is not touched."""
    cfg = to_run_config(compose_cfg(TINY + ["train.episodes=8", "train.eval_every=0",
                                            "train.checkpoint_every=0", "algo.normalise_rewards=true"]))
    trainer = Trainer(cfg, tmp_path)
    trainer.train()
    # every transition the buffer holds, as stored (reading through the buffer applies its transforms), [N]
    stored = trainer.buffer.storage[: len(trainer.buffer)].clone()
    raw = stored.get(("next", "agents", "reward")).numpy()  # [N, n, 1]
    mean, std = trainer.reward_statistics()
    np.testing.assert_allclose(mean.numpy(), raw.mean(0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(std.numpy(), raw.std(0), rtol=1e-5)

    seen = {}
    loss = trainer.loss

    def spy(term):
        """Records what a loss term of the update reads (the same normalised sample for both)."""
        original = getattr(loss, term)

        def recorded(td):
            seen.setdefault("reward", []).append(td.get(("next", "agents", "reward")).clone())
            seen["lambda"] = td.get(("next", "agents", "lambda")).clone()
            seen["index"] = td.get("index").clone()
            return original(td)
        return recorded

    loss.qvalue_loss, loss.actor_loss = spy("qvalue_loss"), spy("actor_loss")
    trainer.update()
    index = seen["index"].numpy()
    expected = (raw[index] - raw.mean(0)) / raw.std(0)
    assert len(seen["reward"]) == 2  # the critic step and the policy step
    for reward in seen["reward"]:
        np.testing.assert_allclose(reward.numpy(), expected, rtol=1e-4, atol=1e-5)
    np.testing.assert_array_equal(seen["lambda"].numpy(),
                                  stored.get(("next", "agents", "lambda")).numpy()[index])
    kept = trainer.buffer.storage[: len(trainer.buffer)].get(("next", "agents", "reward")).numpy()
    assert np.abs(raw - kept).max() == 0.0  # the storage keeps raw rewards
