"""Reading finished runs of ``damac-train`` back: what each run is (method, scenario, seed) and its curves.

A run directory holds ``config.yaml`` (the :class:`~torchrl_damac.train.config.RunConfig`), ``eval.csv``
(one greedy evaluation per row), ``eval_episodes.csv`` (every greedy episode of every evaluation) and
``train.csv`` (one row per training episode, with the run's ``wall_time`` so far).
:func:`read_run` turns one into a :class:`Run`; :func:`method_label` names the run the way the paper's
tables do, from its settings alone, so runs made by any command (a sweep, ``scripts/run.sh``, a cluster)
are labelled alike.
"""
from __future__ import annotations

import csv
import gzip
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

__all__ = ["algorithm_titles", "Run", "method_label", "read_run", "find_runs"]


def _scenario_name(env: dict) -> str:
    """A run's scenario: ``env.name``, or for ``env.name=vmas`` the VMAS scenario ``env.scenario``."""
    if env["name"] == "vmas" and env.get("scenario"):
        return env["scenario"]
    return env["name"]


@lru_cache(maxsize=1)
def algorithm_titles() -> dict[str, str]:
    """The tables' names of the algorithms, ``{algo.name: title}``, as the algorithms give them
    (:attr:`~torchrl_damac.algorithms.base.Algorithm.title`)."""
    from torchrl_damac.algorithms import ALGORITHMS  # torch and TorchRL: only once a label is asked for

    return {name: cls.title for name, cls in ALGORITHMS.items()}


def _number(value: float) -> str:
    """``1.0 -> "1"``, ``0.01 -> "0.01"``: a setting as it reads in a label."""
    return f"{float(value):g}"


def method_label(algo: dict) -> str:
    """The tables' name of a run from its ``algo`` settings.

    ``DAMAC`` is the paper's (beta = 1, no entropy term); other settings add a suffix in brackets:
    ``DAMAC (beta=0)``, ``DAMAC (entropy 0.01)``, ``DAMAC (beta=0, entropy 0.01)``, ``DAMAC (beta=3)``.
    A baseline at its own beta = 0 is its bare name (``MAAC``); with lambda it is ``MAAC (+lambda, beta=1)``
    (``MAPPO (+lambda potential, beta=1)`` with ``algo.lambda_shaping=potential``).
    """
    name = algo["name"]
    title = algorithm_titles().get(name, name.upper())
    beta = float(algo.get("beta", 0.0))
    parts = []
    if name == "damac":
        if beta != 1.0:
            parts.append(f"beta={_number(beta)}")
        if float(algo.get("entropy_coeff", 0.0)) != 0.0:
            parts.append(f"entropy {_number(algo['entropy_coeff'])}")
    elif beta != 0.0:
        shaping = algo.get("lambda_shaping", "next")  # r + beta lambda(o'), the paper's "X + lambda"
        parts.append(f"+lambda{'' if shaping == 'next' else ' ' + shaping}, beta={_number(beta)}")
    return f"{title} ({', '.join(parts)})" if parts else title


@dataclass
class Run:
    """One run's identity and curves.

    Attributes:
        path: the run directory.
        method: the tables' name (:func:`method_label`).
        variant: the method without its beta (``DAMAC`` or ``DAMAC (entropy 0.01)``), for Table III.
        algorithm, beta, seed: from the config.
        scenario: ``env.name`` (a VMAS run's ``env.scenario``); ``max_steps`` the episode length the run
            used.
        episodes: training episodes at each evaluation ``[K]``; ``env_steps`` ``[K]``.
        returns: mean greedy return at each evaluation ``[K]``; ``success`` ``[K]``.
        episode_returns: ``[K, E]`` the greedy episodes' returns (``E`` evaluation episodes), if logged;
            ``episode_success`` ``[K, E]`` their success, likewise.
        wall_time: ``[K]`` training wall time (s) at each evaluation, or None: eval.csv's ``wall_time``
            column where it has one, else train.csv's ``wall_time`` of the last training episode at or
            before the evaluation (0 at episode 0); the process's, so shared by the seeds of a run of
            ``train.num_seeds`` > 1, and the machine's (compare it only between runs of one machine).
        target_episodes: the run's ``train.episodes`` (``finished`` once its last evaluation reaches it).
    """

    path: Path
    method: str
    variant: str
    algorithm: str
    beta: float
    seed: int
    scenario: str
    max_steps: int | None
    episodes: np.ndarray
    env_steps: np.ndarray
    returns: np.ndarray
    success: np.ndarray
    episode_returns: np.ndarray | None = field(default=None, repr=False)
    target_episodes: int | None = None
    episode_success: np.ndarray | None = field(default=None, repr=False)
    wall_time: np.ndarray | None = field(default=None, repr=False)

    @property
    def finished(self) -> bool:
        """The run has evaluated after its last episode (an unfinished run is still being trained)."""
        return self.target_episodes is None or (len(self.episodes) > 0
                                                and self.episodes[-1] >= self.target_episodes)


def _read_csv(path: Path) -> list[dict]:
    with path.open() as f:
        return list(csv.DictReader(f))


def read_run(path) -> Run:
    """A :class:`Run` from a run directory (``config.yaml`` and ``eval.csv`` must be there)."""
    from omegaconf import OmegaConf

    path = Path(path)
    for name in ("config.yaml", "eval.csv"):
        if not (path / name).exists():
            raise FileNotFoundError(f"{path} holds no {name}: not a run directory of damac-train")
    cfg = OmegaConf.to_container(OmegaConf.load(path / "config.yaml"))
    rows = _read_csv(path / "eval.csv")
    column = lambda key, rows=rows: np.array([float(r[key]) for r in rows])  # noqa: E731
    episode_returns = episode_success = None
    if (path / "eval_episodes.csv").exists():
        per_episode = _read_csv(path / "eval_episodes.csv")
        by_eval: dict[float, list[tuple[float, float]]] = {}
        for r in per_episode:
            value = (float(r["return"]), float(r.get("success", "nan")))
            by_eval.setdefault(float(r["episode"]), []).append(value)
        if (by_eval and len({len(v) for v in by_eval.values()}) == 1
                and sorted(by_eval) == column("episode").tolist()):
            values = np.array([by_eval[e] for e in column("episode")])  # [K, E, 2]
            episode_returns = values[..., 0]
            episode_success = None if np.isnan(values[..., 1]).any() else values[..., 1]
    wall_time = (column("wall_time") if rows and "wall_time" in rows[0]
                 else _train_wall_time(path, column("episode")))
    algo = cfg["algo"]
    return Run(
        path=path, method=method_label(algo), variant=method_label({**algo, "beta": 1.0}),
        algorithm=algo["name"], beta=float(algo.get("beta", 0.0)), seed=int(cfg["seed"]),
        scenario=_scenario_name(cfg["env"]), max_steps=cfg["env"].get("max_steps"),
        episodes=column("episode"), env_steps=column("env_steps"), returns=column("return"),
        success=column("success"), episode_returns=episode_returns,
        target_episodes=cfg.get("train", {}).get("episodes"), episode_success=episode_success,
        wall_time=wall_time,
    )


def _train_wall_time(path: Path, episodes: np.ndarray) -> np.ndarray | None:
    """``[K]`` train.csv's (or train.csv.gz's) ``wall_time`` of the last training episode at or before
    each evaluation episode (0 before the first); None without a train.csv that has the column."""
    if (path / "train.csv").exists():
        rows = _read_csv(path / "train.csv")
    elif (path / "train.csv.gz").exists():  # as benchmarks/keep_runs.py commits it
        with gzip.open(path / "train.csv.gz", "rt") as f:
            rows = list(csv.DictReader(f))
    else:
        return None
    if not rows or "wall_time" not in rows[0]:
        return None
    done = np.array([float(r["episode"]) for r in rows])
    wall = np.array([float(r["wall_time"]) for r in rows])
    order = np.argsort(done, kind="stable")
    done, wall = done[order], wall[order]
    k = np.searchsorted(done, episodes, side="right") - 1
    return np.where(k >= 0, wall[np.maximum(k, 0)], 0.0)


def find_runs(root) -> list[Run]:
    """Every run directory under ``root`` (a directory holding ``config.yaml`` and ``eval.csv``), sorted
    by path."""
    root = Path(root)
    return [read_run(p.parent) for p in sorted(root.rglob("eval.csv")) if (p.parent / "config.yaml").exists()]
