"""Fake run directories, as damac-train leaves them, for the analysis tests."""
import csv

import pytest
from omegaconf import OmegaConf


def write_run_dir(root, name, returns, *, algo="damac", beta=1.0, entropy=0.0, seed=0, scenario="bottleneck",
                  max_steps=None, per_episode=None, every=100, target=None, success=None, wall_time=None):
    """A run directory: config.yaml, eval.csv and (with ``per_episode``) eval_episodes.csv.

    Args:
        returns: ``[K]`` the mean greedy return of each evaluation (at episodes 0, every, 2 every, ...).
        per_episode: ``[K, E]`` the greedy episodes' returns (their success is the evaluation's).
        success: ``[K]`` greedy success (0.5 at every evaluation when None).
        wall_time: ``[K]`` seconds, written as an eval.csv column when given.
    """
    path = root / name
    path.mkdir(parents=True)
    algo_cfg = {"name": algo, "beta": beta}
    if algo in ("damac", "maac"):
        algo_cfg["entropy_coeff"] = entropy
    cfg = {"algo": algo_cfg, "seed": seed, "env": {"name": scenario, "max_steps": max_steps}}
    if target is not None:
        cfg["train"] = {"episodes": target}
    OmegaConf.save(OmegaConf.create(cfg), path / "config.yaml")
    episodes = [k * every for k in range(len(returns))]
    success = [0.5] * len(returns) if success is None else success
    with (path / "eval.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["episode", "env_steps", "updates", "return", "return_std", "success", "collisions",
                    "lambda"] + (["wall_time"] if wall_time is not None else []))
        for k, (e, r) in enumerate(zip(episodes, returns)):
            extra = [wall_time[k]] if wall_time is not None else []
            w.writerow([e, 200 * e, 0, r, 0.0, success[k], 0, ""] + extra)
    if per_episode is not None:
        with (path / "eval_episodes.csv").open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["episode", "env_steps", "eval_episode", "return", "success", "collisions"])
            for k, (e, values) in enumerate(zip(episodes, per_episode)):
                for j, v in enumerate(values):
                    w.writerow([e, 200 * e, j, v, success[k], 0])
    return path


@pytest.fixture
def write_run():
    """:func:`write_run_dir`."""
    return write_run_dir
