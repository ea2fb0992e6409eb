"""What restartable sweeps rely on: ``method=`` presets and ``resume=auto`` in a run's own directory."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest
from hydra import compose, initialize_config_module

from torchrl_damac.train.app import to_run_config
from torchrl_damac.train.overrides import check_overrides, method_algorithm
from torchrl_damac.train.config import register_configs

TINY = ["env.num_envs=2", "env.max_steps=20", "train.eval_every=2", "train.eval_episodes=2",
        "train.batch_size=16", "train.buffer_size=1000", "train.steps_per_update=10",
        "train.checkpoint_every=2", "train.progress=false", "logger=none"]


def compose_run(overrides):
    register_configs()
    with initialize_config_module(config_module="torchrl_damac.conf", version_base="1.3"):
        return to_run_config(compose(config_name="config", overrides=overrides))


@pytest.mark.parametrize("method, algo, beta, entropy", [
    ("damac", "damac", 1.0, 0.0), ("damac_ent", "damac", 1.0, 0.01), ("damac_quick", "damac", 2.0, 0.01),
    ("maac", "maac", 0.0, 0.01), ("coma", "coma", 0.0, None), ("maddpg", "maddpg", 0.0, None),
    ("mappo", "mappo", 0.0, 0.01),
])
def test_a_method_selects_its_algorithm_and_settings(method, algo, beta, entropy):
    cfg = compose_run([f"method={method}"])
    assert (cfg.algo.name, cfg.algo.beta) == (algo, beta)
    if entropy is not None:
        assert cfg.algo.entropy_coeff == entropy
    assert method_algorithm(method) == algo
    assert compose_run([f"method={method}", "algo.beta=3"]).algo.beta == 3.0  # the command line wins


def test_the_quick_start_method_departs_from_the_paper_only_where_it_says():
    quick, paper = compose_run(["method=damac_quick"]), compose_run([])
    assert quick.env.lambda_floor == 0.0 and paper.env.lambda_floor == 0.5
    assert quick.algo.entropy_coeff == 0.01 and paper.algo.entropy_coeff == 0.0


def test_method_keys_are_checked_against_the_method_algorithm():
    check_overrides(["method=maac", "algo.heads=2"])  # a MAAC key under method=maac
    with pytest.raises(ValueError, match="config key algo.heads does not exist"):
        check_overrides(["method=damac", "algo.heads=2"])
    with pytest.raises(ValueError, match=r"method=nope is not allowed: known method configs are \[.*'damac'"):
        check_overrides(["method=nope"])
    check_overrides(["method=damac,maac", "algo.heads=2"])  # a sweep over methods: each run checks its own


def test_a_scenarios_own_options_are_free_form_keys():
    check_overrides(["env=vmas", "env.scenario=passage", "+env.scenario_kwargs.n_passages=4"])
    with pytest.raises(ValueError, match=r"config key env.scenario_kwrgs.n_passages does not exist; env has"):
        check_overrides(["env=vmas", "+env.scenario_kwrgs.n_passages=4"])


@pytest.mark.parametrize("launcher, plugin", [("submitit_slurm", "hydra_plugins.hydra_submitit_launcher"),
                                             ("submitit_slurm_cpu", "hydra_plugins.hydra_submitit_launcher"),
                                             ("ray_local", "hydra_plugins.hydra_ray_launcher")])
def test_a_launcher_without_its_plugin_is_one_line_naming_the_extra(monkeypatch, capsys, launcher, plugin):
    import importlib.util

    from torchrl_damac.train.app import main

    find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == plugin else find_spec(name, *a))
    monkeypatch.setattr(sys, "argv", ["damac-train", "-m", f"hydra/launcher={launcher}", "seed=0,1"])
    with pytest.raises(SystemExit) as exit_:
        main()
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and err.count("\n") == 1, err
    assert err.startswith(f"damac-train: hydra/launcher={launcher} needs the Hydra plugin {plugin}")
    assert err.rstrip().endswith('pip install "torchrl_damac[launchers]"')
    check_overrides(["hydra/launcher=joblib", "seed=0,1"])  # an installed launcher passes


def _app(run_dir, *overrides):
    return subprocess.run([sys.executable, "-m", "torchrl_damac.train", f"hydra.run.dir={run_dir}",
                           "resume=auto", *TINY, *overrides], capture_output=True, text=True)


@pytest.mark.parametrize("overrides, env_dir", [
    (["env=bottleneck"], "bottleneck"),
    (["env=crossing_corridor"], "crossing_corridor"),
    (["env=custom", "env.map_file=docs/maps/two_doors.txt"], "custom_two_doors"),
    (["env=vmas", "env.scenario=passage"], "vmas_passage"),
])
def test_run_directories_name_the_scenario_so_a_sweep_over_scenarios_does_not_collide(overrides, env_dir):
    register_configs()
    with initialize_config_module(config_module="torchrl_damac.conf", version_base="1.3"):
        hydra_cfg = compose(config_name="config", overrides=["seed=3", "algo.beta=2", *overrides],
                            return_hydra_config=True).hydra
    assert hydra_cfg.sweep.subdir == f"{env_dir}/damac_beta2.0/seed3"
    assert hydra_cfg.run.dir.startswith(f"outputs/{env_dir}/damac_beta2.0/seed3/")


@pytest.mark.slow  # launches the app in a subprocess
def test_auto_resume_starts_continues_skips_and_refuses_another_run(tmp_path):
    run_dir = tmp_path / "run"
    first = _app(run_dir, "train.episodes=2")
    assert first.returncode == 0, first.stderr
    first_eval = run_dir / "trajectories" / "eval_0000000.npy"
    started = first_eval.stat().st_mtime_ns

    more = _app(run_dir, "train.episodes=4")  # continues from the checkpoint at episode 2
    assert more.returncode == 0, more.stderr
    assert len((run_dir / "train.csv").read_text().splitlines()) == 1 + 4
    assert first_eval.stat().st_mtime_ns == started  # not evaluated again from scratch

    files = {p: p.read_bytes() for p in run_dir.rglob("*") if p.is_file() and ".hydra" not in p.parts}
    again = _app(run_dir, "train.episodes=4")
    assert again.returncode == 0 and "is finished (4 episodes" in again.stderr
    other = _app(run_dir, "train.episodes=4", "algo.beta=0")
    assert other.returncode == 2
    assert "holds a run with algo.beta=1.0, this command has algo.beta=0.0" in other.stderr
    assert {p: p.read_bytes() for p in run_dir.rglob("*") if p.is_file() and ".hydra" not in p.parts} == files


@pytest.mark.slow  # launches the app in a subprocess
def test_auto_resume_without_a_checkpoint_starts_again_cleanly(tmp_path):
    run_dir = tmp_path / "run"
    assert _app(run_dir, "train.episodes=2").returncode == 0
    reference = (run_dir / "eval.csv").read_text()
    (run_dir / "checkpoint.pt").unlink()  # as if killed before its first checkpoint
    (run_dir / "finished.json").unlink()
    assert _app(run_dir, "train.episodes=2").returncode == 0
    assert (run_dir / "eval.csv").read_text() == reference  # the stale rows went, the same rows came back


@pytest.mark.slow  # launches the app in a subprocess
def test_a_finished_run_kept_without_its_checkpoint_is_skipped_not_retrained(tmp_path):
    """A sweep committed to git keeps its runs' tables and ``finished.json`` but not ``checkpoint.pt``."""
    run_dir = tmp_path / "run"
    assert _app(run_dir, "train.episodes=2").returncode == 0
    finished = json.loads((run_dir / "finished.json").read_text())
    assert finished["episodes"] == 2
    # where it was made, for the manifest of committed runs
    assert set(finished["provenance"]) == {"commit", "machine", "device", "torch", "torchrl"}
    (run_dir / "checkpoint.pt").unlink()
    files = {p: p.read_bytes() for p in run_dir.rglob("*") if p.is_file() and ".hydra" not in p.parts}
    again = _app(run_dir, "train.episodes=2")
    assert again.returncode == 0 and "is finished (2 episodes" in again.stderr
    longer = _app(run_dir, "train.episodes=4")
    assert (longer.returncode == 2
            and "finished run of 2 episodes kept without its checkpoint.pt" in longer.stderr)
    other = _app(run_dir, "train.episodes=2", "algo.beta=0")
    assert other.returncode == 2 and "holds a run with algo.beta=1.0" in other.stderr
    assert {p: p.read_bytes() for p in run_dir.rglob("*") if p.is_file() and ".hydra" not in p.parts} == files


@pytest.mark.slow  # launches the app in a subprocess
def test_a_run_saved_before_a_setting_existed_still_continues(tmp_path):
    """A sweep spanning releases: ``config.yaml`` written before ``train.num_seeds`` existed matches a command
    that leaves it at its default, and a command that sets it otherwise is still refused."""
    import yaml

    run_dir = tmp_path / "run"
    assert _app(run_dir, "train.episodes=2").returncode == 0
    saved = yaml.safe_load((run_dir / "config.yaml").read_text())
    del saved["train"]["num_seeds"]
    (run_dir / "config.yaml").write_text(yaml.safe_dump(saved))
    more = _app(run_dir, "train.episodes=4")
    assert more.returncode == 0, more.stderr
    assert len((run_dir / "train.csv").read_text().splitlines()) == 1 + 4
    other = _app(run_dir, "train.episodes=4", "train.num_seeds=2")
    assert other.returncode == 2 and (
        "holds a run with train.num_seeds=1, this command has train.num_seeds=2" in other.stderr)
