"""Runs in marl-eval's raw-data JSON layout (InstaDeep's marl-eval, Gorsane et al., NeurIPS 2022), in the
form its own checker, ``marl_eval.utils.diagnose_data_errors.DiagnoseData(raw).check_data()``, accepts::

    {env: {task: {algorithm: {"run_<seed>": {
        "step_<k>": {"step_count": env steps, "return": [greedy episodes' returns], "success": [...]},
        ...,
        "absolute_metrics": {"return": [...], "success": [...]},
    }}}}

What the checker demands, and how :func:`to_marl_eval` meets it:

* **no commas in algorithm names** (marl-eval splits on them): every ``,`` of a method name is replaced by
  ``;`` (:func:`algorithm_name`: ``DAMAC (beta=0, entropy 0.01)`` -> ``DAMAC (beta=0; entropy 0.01)``); two
  names that then collide, also when lower-cased (marl-eval lower-cases every key), are refused;
* **the same algorithms in every task of an environment**: an algorithm missing from a task is dropped
  from the whole environment, with a :class:`MarlEvalWarning` that names it and the task;
* **the same runs**: only the seeds that every (task, algorithm) of the environment has are kept; the
  others are dropped with a warning;
* **the same steps**: each task keeps the evaluation episodes common to all its kept runs, and every task
  of the environment the first ``n`` of them (``n`` the smallest such count); runs lose their later
  evaluations with a warning (a run still training, or tasks of different lengths);
* **only metric keys in a step**: ``step_count`` (marl-eval's own key, which its checker skips) and the
  metrics ``return`` and ``success``, lists over the evaluation's greedy episodes (one-element lists with
  the evaluation's mean where ``eval_episodes.csv`` is missing); ``absolute_metrics`` has the same metrics.

``absolute_metrics`` in marl-eval is the best policy re-evaluated on 10x the evaluation episodes. No such
re-evaluation exists yet: by default (:func:`best_evaluation`) it is **an approximation, the kept
evaluation with the best mean return** (its own episodes; biased upwards, the maximum of several noisy
evaluations). The hook is ``absolute=``: a function ``Run -> {"return": [...], "success": [...]}`` that
reads a re-evaluation replaces it.

``per_task=True`` makes each task an environment of its own (``torchrl_damac_<task>``), so that tasks with
different seeds or schedules (the small scale: Bottleneck 3 seeds x 26 evaluations, Crossing Corridor 2 x 4)
keep all their data; within one task the rules above still apply. ``task`` is the scenario (with
``_<steps>steps`` when the episode length is not the scenario's own).
"""
from __future__ import annotations

import json
import warnings
from collections import defaultdict
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from .runs import Run

__all__ = ["ENV_NAME", "MarlEvalWarning", "algorithm_name", "task_name", "best_evaluation", "to_marl_eval",
           "write_marl_eval", "read_marl_eval"]

ENV_NAME = "torchrl_damac"


class MarlEvalWarning(UserWarning):
    """Runs, algorithms or evaluations left out of the marl-eval file to make its layout valid."""


def algorithm_name(method: str) -> str:
    """The marl-eval name of a table's method: its commas replaced by semicolons (marl-eval forbids
    commas)."""
    return method.replace(",", ";")


def task_name(run: Run, default_steps: dict | None = None) -> str:
    """``bottleneck``, or ``crossing_corridor_500steps`` for a run whose episode length differs from
    ``default_steps[scenario]`` (the scenario's own length when given)."""
    default = (default_steps or {}).get(run.scenario)
    if run.max_steps is not None and run.max_steps != default:
        return f"{run.scenario}_{run.max_steps}steps"
    return run.scenario


def _metrics(run: Run, k: int) -> dict[str, list[float]]:
    """``{"return": [E], "success": [E]}`` of evaluation ``k`` (the evaluation's mean where not logged)."""
    returns = ([float(v) for v in run.episode_returns[k]] if run.episode_returns is not None
               else [float(run.returns[k])])
    success = ([float(v) for v in run.episode_success[k]] if run.episode_success is not None
               else [float(run.success[k])])
    return {"return": returns, "success": success}


def best_evaluation(run: Run, kept: np.ndarray) -> dict[str, list[float]]:
    """The default ``absolute_metrics``: the metrics of the evaluation with the best mean return among the
    ``kept [n]`` evaluation indices (an approximation of marl-eval's re-evaluation of the best policy)."""
    k = int(kept[int(np.argmax(run.returns[kept]))])
    return _metrics(run, k)


def _warn(message: str) -> None:
    warnings.warn(message, MarlEvalWarning, stacklevel=3)


def _environment(env: str, tasks: dict[str, dict[str, dict[int, Run]]], absolute: Callable) -> dict:
    """One environment's ``{task: {algorithm: {run: steps}}}``, aligned (see the module docstring);
    ``absolute(run, kept indices)`` gives a run's ``absolute_metrics``."""
    algorithms = set.intersection(*(set(t) for t in tasks.values()))
    for task, cells in sorted(tasks.items()):
        for algorithm in sorted(set(cells) - algorithms):
            missing = sorted(t for t, c in tasks.items() if algorithm not in c)
            _warn(f"marl-eval: dropped {algorithm!r} on {task!r} from environment {env!r}: the environment's "
                  f"task(s) {missing} have no run of it")
    if not algorithms:
        raise ValueError(f"marl-eval: no algorithm is in every task of environment {env!r}: {sorted(tasks)}")
    seeds = set.intersection(*(set(tasks[t][a]) for t in tasks for a in algorithms))
    if not seeds:
        raise ValueError(f"marl-eval: no seed is in every (task, algorithm) of environment {env!r}")
    for task, cells in sorted(tasks.items()):
        for algorithm in sorted(algorithms):
            extra = sorted(set(cells[algorithm]) - seeds)
            if extra:
                _warn(f"marl-eval: dropped seed(s) {extra} of {algorithm!r} on {task!r} from environment "
                      f"{env!r}: its other cells have only seeds {sorted(seeds)}")
    common = {}  # task -> the evaluation episodes every kept run of it has
    for task, cells in tasks.items():
        runs = [cells[a][s] for a in algorithms for s in seeds]
        common[task] = sorted(set.intersection(*(set(r.episodes.tolist()) for r in runs)))
    n = min(len(e) for e in common.values())
    if n == 0:
        raise ValueError(f"marl-eval: the runs of environment {env!r} share no evaluation episode")
    out: dict = {}
    for task, cells in sorted(tasks.items()):
        episodes = common[task][:n]
        for algorithm in sorted(algorithms):
            for seed in sorted(seeds):
                run = cells[algorithm][seed]
                kept = np.flatnonzero(np.isin(run.episodes, episodes))
                if len(kept) < len(run.episodes):
                    _warn(f"marl-eval: {algorithm!r} on {task!r}, seed {seed}: kept {len(kept)} of its "
                          f"{len(run.episodes)} evaluations (up to episode {episodes[-1]:.0f}), the steps "
                          f"every run of environment {env!r} has")
                steps = {f"step_{j}": {"step_count": int(run.env_steps[k]), **_metrics(run, k)}
                         for j, k in enumerate(kept)}
                best = absolute(run, kept)
                steps["absolute_metrics"] = {"return": [float(v) for v in best["return"]],
                                             "success": [float(v) for v in best["success"]]}
                out.setdefault(task, {}).setdefault(algorithm_name(algorithm), {})[f"run_{seed}"] = steps
    return out


def to_marl_eval(runs: Iterable[Run], default_steps: dict | None = None, per_task: bool = False,
                 absolute: Callable | None = None) -> dict:
    """The raw-data dictionary of ``runs`` (see the module docstring), valid for marl-eval's checker.

    Args:
        runs: finished or unfinished runs; two of one (task, method, seed) are refused.
        default_steps: ``{scenario: episode length}``, for :func:`task_name`.
        per_task: one environment per task (``torchrl_damac_<task>``) instead of one, ``torchrl_damac``.
        absolute: ``Run -> {"return": [...], "success": [...]}``, the re-evaluation of the run's best policy;
            None: :func:`best_evaluation`, the best kept evaluation (an approximation).

    Warns :class:`MarlEvalWarning` for every algorithm, seed or evaluation left out.
    """
    grouped: dict = defaultdict(lambda: defaultdict(dict))  # env -> task -> method -> seed -> run
    names: dict[str, str] = {}
    for run in runs:
        task = task_name(run, default_steps)
        env = f"{ENV_NAME}_{task}" if per_task else ENV_NAME
        key = algorithm_name(run.method).lower()
        if names.setdefault(key, run.method) != run.method:
            raise ValueError(f"marl-eval: methods {names[key]!r} and {run.method!r} get one name, {key!r}")
        cell = grouped[env][task].setdefault(run.method, {})
        if run.seed in cell:
            raise ValueError(f"two runs of {run.method} on {task} with seed {run.seed}: "
                             f"{cell[run.seed].path} and {run.path}")
        cell[run.seed] = run
    hook = best_evaluation if absolute is None else (lambda run, kept: absolute(run))
    return {env: _environment(env, tasks, hook) for env, tasks in sorted(grouped.items())}


def write_marl_eval(runs: Iterable[Run], path, default_steps: dict | None = None, per_task: bool = False,
                    absolute: Callable | None = None) -> Path:
    """:func:`to_marl_eval` written as JSON to ``path``; returns the path."""
    path = Path(path)
    path.write_text(json.dumps(to_marl_eval(runs, default_steps, per_task, absolute), indent=1))
    return path


def read_marl_eval(path) -> dict[tuple[str, str, str, int], dict[str, np.ndarray]]:
    """Read a raw-data file back: ``{(env, task, algorithm, seed): {"step_count" [n], "return" [n] (mean per
    step), "success" [n], "absolute_return" (mean)}}``."""
    raw = json.loads(Path(path).read_text())
    out = {}
    for env, tasks in raw.items():
        for task, algorithms in tasks.items():
            for algorithm, runs in algorithms.items():
                for run_key, steps in runs.items():
                    keys = sorted((k for k in steps if k.startswith("step_")),
                                  key=lambda k: int(k.split("_")[1]))
                    out[(env, task, algorithm, int(run_key.split("_")[1]))] = {
                        "step_count": np.array([steps[k]["step_count"] for k in keys]),
                        "return": np.array([np.mean(steps[k]["return"]) for k in keys]),
                        "success": np.array([np.mean(steps[k]["success"]) for k in keys]),
                        "absolute_return": float(np.mean(steps["absolute_metrics"]["return"])),
                    }
    return out
