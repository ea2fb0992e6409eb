"""After training: a policy loaded in one call plays the run's own evaluation episodes exactly as the
training loop's last evaluation did; ``policy.pt`` is small and loads the same actor; ``damac-eval`` writes
its files and refuses what is not a run with one line."""
from __future__ import annotations

import csv
import json
import subprocess
import sys
import types

import pytest
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_damac.train.app import run, to_run_config
from torchrl_damac.train.evaluate import _write_mp4_if_possible, evaluate_run
from torchrl_damac.train.policy import POLICY_FILE, load_policy, make_run_env, run_config, save_policy

from test_app import TINY, compose_cfg

QUIET = ["logger=none", "train.figures=none"]


def _train(run_dir, *extra):
    run(to_run_config(compose_cfg([*TINY, *QUIET, *extra])), run_dir)
    return run_dir


def _last_eval_row(run_dir) -> dict:
    with (run_dir / "eval.csv").open() as f:
        return list(csv.DictReader(f))[-1]


def _greedy_return(policy, env, steps, seed) -> float:
    env.set_seed(seed)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        data = env.rollout(steps, policy, break_when_any_done=False)
    return float(data.get(("next", "agents", "reward")).sum((1, 2, 3)).mean())


@pytest.fixture(scope="module")
def damac_run(tmp_path_factory):
    return _train(tmp_path_factory.mktemp("damac") / "run", "method=damac_ent")


def test_a_loaded_policy_replays_the_last_evaluation(damac_run):
    """An independent replay: the policy from the run directory, on the env built from its config.yaml,
    returns what eval.csv's last row recorded (the same fixed evaluation episodes, the final networks)."""
    cfg = run_config(damac_run)
    policy = load_policy(damac_run)
    env = make_run_env(damac_run, num_envs=cfg.train.eval_episodes)
    replay = _greedy_return(policy, env, env.base_env.scenario.max_steps, cfg.train.eval_seed)
    assert replay == pytest.approx(float(_last_eval_row(damac_run)["return"]), rel=1e-5, abs=1e-4)


def test_the_policy_file_is_small_and_loads_the_same_actor(damac_run, tmp_path):
    checkpoint_policy = load_policy(damac_run / "checkpoint.pt")
    path = save_policy(checkpoint_policy, run_config(damac_run), tmp_path / POLICY_FILE)
    assert path.stat().st_size < (damac_run / "checkpoint.pt").stat().st_size / 5  # no critics, Adam, buffer
    from_file = load_policy(path)
    for (k, a), (k2, b) in zip(checkpoint_policy.state_dict().items(), from_file.state_dict().items()):
        assert k == k2 and torch.equal(a, b)
    env = make_run_env(path, num_envs=2)
    assert _greedy_return(from_file, env, 20, 7) == _greedy_return(checkpoint_policy, env, 20, 7)


def test_policies_of_seeds_side_by_side_come_from_the_shared_checkpoint(tmp_path):
    run_dir = _train(tmp_path / "pair", "method=damac_ent", "train.num_seeds=2", "seed=3")
    for replica, seed in enumerate((3, 4)):
        policy = load_policy(run_dir / "checkpoint.pt", replica=replica)
        cfg = run_config(run_dir / f"seed{seed}")
        env = make_run_env(run_dir / f"seed{seed}", num_envs=cfg.train.eval_episodes)
        replay = _greedy_return(policy, env, env.base_env.scenario.max_steps, cfg.train.eval_seed)
        assert replay == pytest.approx(float(_last_eval_row(run_dir / f"seed{seed}")["return"]),
                                       rel=1e-5, abs=1e-4)
    with pytest.raises(ValueError, match=r"holds 2 seeds side by side .*replica=None is not allowed"):
        load_policy(run_dir / "checkpoint.pt")


def test_damac_eval_writes_metrics_episodes_gif_and_heatmap(damac_run, tmp_path):
    metrics = evaluate_run(damac_run, tmp_path / "ev", episodes=3, seed=11, env_overrides={"max_steps": 30})
    assert {p.name for p in (tmp_path / "ev").iterdir()} >= {"metrics.json", "episodes.csv", "rollout.gif",
                                                             "heatmap.png"}
    saved = json.loads((tmp_path / "ev" / "metrics.json").read_text())
    assert (saved["episodes"], saved["seed"], saved["max_steps"], saved["mode"]) == (3, 11, 30, "greedy")
    rows = list(csv.DictReader((tmp_path / "ev" / "episodes.csv").open()))
    assert len(rows) == 3
    assert metrics["return"] == pytest.approx(sum(float(r["return"]) for r in rows) / 3, rel=1e-6)
    env = make_run_env(damac_run, num_envs=3, max_steps=30)
    assert metrics["return"] == pytest.approx(_greedy_return(load_policy(damac_run), env, 30, 11), rel=1e-6)
    stochastic = evaluate_run(damac_run, tmp_path / "st", episodes=3, seed=11, stochastic=True, video=False)
    assert stochastic["mode"] == "stochastic" and not (tmp_path / "st" / "rollout.gif").exists()


def test_mp4_goes_through_torchcodecs_encoder_when_it_is_there(damac_run, tmp_path, monkeypatch):
    calls = {}

    class FakeEncoder:  # torchcodec's VideoEncoder(frames [N, 3, H, W] uint8, frame_rate).to_file(path)
        def __init__(self, frames, frame_rate):
            calls.update(shape=tuple(frames.shape), dtype=frames.dtype, rate=frame_rate)

        def to_file(self, dest):
            calls["dest"] = dest

    module = types.ModuleType("torchcodec.encoders")
    module.VideoEncoder = FakeEncoder
    monkeypatch.setitem(sys.modules, "torchcodec", types.ModuleType("torchcodec"))
    monkeypatch.setitem(sys.modules, "torchcodec.encoders", module)
    env = make_run_env(damac_run, num_envs=1)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        data = env.rollout(20, load_policy(damac_run), break_when_any_done=False)
    assert _write_mp4_if_possible(env.base_env.scenario, data, tmp_path / "r.mp4") == tmp_path / "r.mp4"
    assert calls["shape"][0] == 21 and calls["shape"][1] == 3 and calls["dtype"] == torch.uint8
    assert calls["dest"] == str(tmp_path / "r.mp4")


@pytest.mark.parametrize("args, message", [
    (["{tmp}/nowhere"], "damac-eval: {tmp}/nowhere holds no policy.pt or checkpoint.pt: not a run of "
                        "damac-train that has checkpointed"),
    (["{run}", "--episodes", "0"],
     "damac-eval: episodes=0 is not allowed: give a positive number of episodes"),
    (["{run}", "--env", "max_stepz=3"], "damac-eval: env setting(s) ['max_stepz'] do not exist"),
])
def test_damac_eval_refuses_bad_input_with_one_line(damac_run, tmp_path, args, message):
    args = [a.format(tmp=tmp_path, run=damac_run) for a in args]
    result = subprocess.run([sys.executable, "-m", "torchrl_damac.train.evaluate", *args,
                             "--out", str(tmp_path / "out")], capture_output=True, text=True)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(message.format(tmp=tmp_path)), result.stderr
    assert not (tmp_path / "out").exists()


def test_the_commands_run_on_a_trained_run(damac_run, tmp_path):
    """damac-eval and damac-compare as a user runs them (their modules' entry points, in a fresh process)."""
    evaluated = subprocess.run([sys.executable, "-m", "torchrl_damac.train.evaluate", str(damac_run),
                                "--episodes", "2", "--no-video", "--out", str(tmp_path / "ev")],
                               capture_output=True, text=True)
    assert evaluated.returncode == 0, evaluated.stderr
    assert evaluated.stdout.startswith(f"damac-eval: greedy policy of {damac_run}")
    assert json.loads((tmp_path / "ev" / "metrics.json").read_text())["episodes"] == 2
    compared = subprocess.run([sys.executable, "-m", "torchrl_damac.analysis.compare", str(damac_run),
                               "--out", str(tmp_path / "cmp"), "--reps", "50"],
                              capture_output=True, text=True)
    assert compared.returncode == 0, compared.stderr
    assert compared.stdout.startswith("damac-compare: 1 runs in 1 groups (one group)")
    assert (tmp_path / "cmp" / "comparison.md").read_text().count("| all runs |") == 1
