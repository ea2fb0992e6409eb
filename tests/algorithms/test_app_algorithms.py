"""Every algorithm through the app: trains on both scenarios, writes the same artifacts, resumes exactly
after a kill, logs the environment's own returns whatever "+ lambda" does to its training rewards."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "train"))
from test_app import compose_cfg, read_rows  # noqa: E402

from torchrl_damac.algorithms import ALGORITHMS  # noqa: E402
from torchrl_damac.train.app import check_overrides, resumed_config, run, to_run_config  # noqa: E402

TINY = ["train.episodes=8", "train.eval_every=4", "train.checkpoint_every=4", "train.batch_size=32",
        "train.buffer_size=2000", "train.eval_episodes=2", "train.progress=false", "env.num_envs=4",
        "env.max_steps=20", "train.steps_per_batch=10", "train.steps_per_update=20", "algo.hidden=16",
        "logger=none"]
SMALL_ALGO = {"coma": ["algo.critic_minibatches=4"], "mappo": ["algo.epochs=2", "algo.minibatches=2"]}
ARTIFACTS = ("train.csv", "eval.csv", "reward_curve.png", "heatmaps.png", "rollout.gif", "checkpoint.pt",
             "config.yaml")


def overrides(algo, *extra):
    return TINY + [f"algo={algo}", *SMALL_ALGO.get(algo, []), *extra]


@pytest.mark.slow  # trains through the app
@pytest.mark.parametrize("env", ["bottleneck", "crossing_corridor"])
@pytest.mark.parametrize("algo", sorted(ALGORITHMS))
def test_every_algorithm_trains_and_writes_the_same_artifacts(tmp_path, algo, env):
    cfg = to_run_config(compose_cfg(overrides(algo, f"env={env}", "algo.beta=1")))
    assert cfg.algo.name == algo and type(cfg.algo) is ALGORITHMS[algo].config_class
    result = run(cfg, tmp_path)
    for name in ARTIFACTS:
        assert (tmp_path / name).stat().st_size > 0, name
    train = read_rows(tmp_path / "train.csv")
    assert [r["episode"] for r in train] == [str(k) for k in range(1, 9)]
    assert int(train[-1]["updates"]) > 0 and train[-1]["loss_actor"] != ""
    assert [r["episode"] for r in read_rows(tmp_path / "eval.csv")] == ["0", "4", "8"]
    assert set(result) >= {"return", "success", "collisions"}


@pytest.mark.slow  # trains through the app
@pytest.mark.parametrize("algo", sorted(ALGORITHMS))
def test_every_algorithm_resumes_exactly(tmp_path, algo):
    run(to_run_config(compose_cfg(overrides(algo))), tmp_path / "unbroken")
    run(to_run_config(compose_cfg(overrides(algo, "train.episodes=4"))), tmp_path / "broken")
    resumed = resumed_config(str(tmp_path / "broken"), ["train.episodes=8"])
    assert type(resumed.algo) is ALGORITHMS[algo].config_class
    run(resumed, tmp_path / "unused")
    for table in ("train.csv", "eval.csv"):
        assert (read_rows(tmp_path / "broken" / table)
                == read_rows(tmp_path / "unbroken" / table)), (algo, table)


@pytest.mark.slow  # trains through the app
@pytest.mark.parametrize("algo", ["maddpg", "mappo"])
def test_lambda_shaping_never_reaches_the_logged_returns(tmp_path, algo):
    """The first batch's episodes are collected before any update, so with the same seed their logged
    returns are equal at beta = 0 and beta = 1: shaping touches only what the loss learns from."""
    rows = {}
    for beta in (0, 1):
        cfg = compose_cfg(overrides(algo, "train.episodes=4", "train.steps_per_batch=20",
                                    f"algo.beta={beta}"))
        run(to_run_config(cfg), tmp_path / str(beta))
        rows[beta] = [r["return"] for r in read_rows(tmp_path / str(beta) / "train.csv")]
    assert rows[0] == rows[1]


def test_reward_shaping_is_for_the_methods_without_lambda_in_their_loss():
    from torchrl_damac.algorithms import build_algorithm

    for name, cls in ALGORITHMS.items():
        algo = build_algorithm(cls.config_class(beta=1.0, hidden=8), 3, 18, 5)
        assert (algo.reward_shaping is None) == cls.lambda_through_loss, name
        assert build_algorithm(cls.config_class(beta=0.0, hidden=8), 3, 18, 5).reward_shaping is None


@pytest.mark.parametrize("argv, message", [
    (["algo=coma", "algo.heads=2"], "config key algo.heads does not exist"),
    (["algo=mappo", "algo.epochs=many"], "algo.epochs=many is not allowed: must be an integer"),
    (["algo=ppo"], "known algo configs are"),
])
def test_algorithm_keys_are_checked_against_the_chosen_algorithm(argv, message):
    with pytest.raises(ValueError, match=message):
        check_overrides(argv)


@pytest.mark.parametrize("override, message", [
    ("algo.lmbda=1.5", "algo.lmbda=1.5"), ("algo.target_update_interval=0", "algo.target_update_interval=0"),
])
def test_bad_algorithm_values_name_the_key(override, message):
    with pytest.raises(ValueError, match=message):
        to_run_config(compose_cfg(["algo=coma", override]))


#: the update diagnostics each algorithm has (train.csv leaves the others empty)
DIAGNOSTICS = {
    "damac": ("q_mean", "target_mean", "advantage_abs", "advantage_std", "entropy"),
    "maac": ("q_mean", "target_mean", "advantage_abs", "advantage_std", "entropy"),
    "maddpg": ("q_mean", "target_mean", "entropy"),
    "coma": ("q_mean", "target_mean", "advantage_abs", "advantage_std", "entropy"),
    "mappo": ("value_mean", "target_mean", "advantage_abs", "advantage_std", "entropy"),
}


@pytest.mark.slow  # trains through the app
@pytest.mark.parametrize("algo", sorted(ALGORITHMS))
def test_every_algorithm_logs_what_a_debugging_person_needs(tmp_path, algo):
    run(to_run_config(compose_cfg(overrides(algo, "train.episodes=4"))), tmp_path)
    last = read_rows(tmp_path / "train.csv")[-1]
    for column in ("q_mean", "value_mean", "target_mean", "advantage_abs", "advantage_std", "entropy"):
        if column in DIAGNOSTICS[algo]:
            # not nan
            assert last[column] != "" and float(last[column]) == float(last[column]), (algo, column)
        else:
            assert last[column] == "", (algo, column)
    if "advantage_abs" in DIAGNOSTICS[algo]:  # the scale of A is not ~0 as its mean is
        assert float(last["advantage_abs"]) > 0 and float(last["advantage_std"]) > 0
    assert 0 < float(last["entropy"]) <= float(__import__("math").log(5)) + 1e-6


def test_potential_shaping_is_chosen_by_algo_lambda_shaping():
    """algo.lambda_shaping=potential shapes MAPPO's (and COMA's, MADDPG's) rewards with the learner's gamma;
    DAMAC and MAAC take lambda in their loss and refuse the key."""
    from torchrl_damac.algorithms import build_algorithm

    mappo = build_algorithm(ALGORITHMS["mappo"].config_class(beta=1.0, hidden=8, lambda_shaping="potential",
                                                             gamma=0.9), 3, 18, 5)
    assert (mappo.reward_shaping.reading, mappo.reward_shaping.gamma) == ("potential", 0.9)
    assert "potential-based" in mappo.describe()["lambda"]
    with pytest.raises(ValueError, match=r"algo.lambda_shaping='potential' is not allowed for damac: it "
                                         r"takes lambda in its loss"):
        build_algorithm(ALGORITHMS["damac"].config_class(lambda_shaping="potential", hidden=8), 3, 18, 5)
    with pytest.raises(ValueError, match=r"algo.lambda_shaping='later' is not allowed: next \| current \| "
                                         r"potential"):
        ALGORITHMS["coma"].config_class(lambda_shaping="later").validate()
