"""Runs in marl-eval's raw-data JSON layout (InstaDeep's marl-eval, Gorsane et al., NeurIPS 2022), so that
its tools, and anyone comparing MARL results, read ours as they read theirs::

    {env: {task: {algorithm: {"run_<seed>": {
        "step_<k>": {"step_count": env steps, "return": [greedy episodes' returns], "success": [...]},
        ...,
        "absolute_metrics": {"return": [...], "success": [...]},   # the last evaluation
    }}}}

``task`` is the scenario (with ``_<steps>steps`` when the episode length is not the scenario's own),
``algorithm`` the tables' method name. Where ``eval_episodes.csv`` is missing (runs from before it was
written), each step holds the evaluation's mean as a one-element list.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Iterable

import numpy as np

from .runs import Run

__all__ = ["ENV_NAME", "task_name", "to_marl_eval", "write_marl_eval", "read_marl_eval"]

ENV_NAME = "torchrl_damac"


def task_name(run: Run, default_steps: dict | None = None) -> str:
    """``bottleneck``, or ``crossing_corridor_500steps`` for a run whose episode length differs from
    ``default_steps[scenario]`` (the scenario's own length when given)."""
    default = (default_steps or {}).get(run.scenario)
    if run.max_steps is not None and run.max_steps != default:
        return f"{run.scenario}_{run.max_steps}steps"
    return run.scenario


def _episode_values(run: Run, k: int) -> list[float]:
    if run.episode_returns is not None:
        return [float(v) for v in run.episode_returns[k]]
    return [float(run.returns[k])]


def to_marl_eval(runs: Iterable[Run], default_steps: dict | None = None) -> dict:
    """The raw-data dictionary of ``runs`` (see the module docstring)."""
    data: dict = {ENV_NAME: {}}
    for run in runs:
        steps = {}
        for k in range(len(run.episodes)):
            steps[f"step_{k}"] = {"step_count": int(run.env_steps[k]), "episode": int(run.episodes[k]),
                                  "return": _episode_values(run, k), "success": [float(run.success[k])]}
        last = len(run.episodes) - 1
        steps["absolute_metrics"] = {"return": _episode_values(run, last), "success": [float(run.success[last])]}
        task = data[ENV_NAME].setdefault(task_name(run, default_steps), {})
        algorithm = task.setdefault(run.method, {})
        key = f"run_{run.seed}"
        if key in algorithm:
            raise ValueError(f"two runs of {run.method} on {task_name(run, default_steps)} with seed {run.seed}: "
                             f"{algorithm[key]['_path']} and {run.path}")
        algorithm[key] = {**steps, "_path": str(run.path)}
    for task in data[ENV_NAME].values():  # the paths only served the duplicate check
        for algorithm in task.values():
            for run in algorithm.values():
                run.pop("_path")
    return data


def write_marl_eval(runs: Iterable[Run], path, default_steps: dict | None = None) -> Path:
    path = Path(path)
    path.write_text(json.dumps(to_marl_eval(runs, default_steps), indent=1))
    return path


def read_marl_eval(path) -> dict[tuple[str, str, str, int], dict[str, np.ndarray]]:
    """Read a raw-data file back: ``{(env, task, algorithm, seed): {"step_count", "return" (mean per
    step), "absolute_return" (mean)}}``."""
    raw = json.loads(Path(path).read_text())
    out = {}
    for env, tasks in raw.items():
        for task, algorithms in tasks.items():
            for algorithm, runs in algorithms.items():
                for run_key, steps in runs.items():
                    keys = sorted((k for k in steps if k.startswith("step_")), key=lambda k: int(k.split("_")[1]))
                    out[(env, task, algorithm, int(run_key.split("_")[1]))] = {
                        "step_count": np.array([steps[k]["step_count"] for k in keys]),
                        "return": np.array([np.mean(steps[k]["return"]) for k in keys]),
                        "absolute_return": float(np.mean(steps["absolute_metrics"]["return"])),
                    }
    return out
