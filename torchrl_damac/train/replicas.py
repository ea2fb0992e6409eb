"""Seeds side by side in one process (``train.num_seeds=R``): R independent replicas of one run.

The R replicas share the process, not their state:

* **envs**: one batched env of ``R * num_envs`` rollouts, replica-major (rollouts ``[r*E, (r+1)*E)`` are
  replica r's); every rollout draws its own episodes from the env's generator;
* **networks and optimiser state**: every parameter's first dimension holds the R replicas' blocks
  (R*n rows in the batched MLPs, see :class:`~torchrl_damac.modules.batched_mlp.BatchedMultiAgentMLP`;
  one block per replica for MAAC's shared attention layers), initialised as the single run of seed
  ``seed + r`` initialises its networks; Adam and ``SoftUpdate`` act elementwise, each replica's loss is
  its own mean (the algorithm reduces per replica) and gradient clipping is per replica, so no gradient
  crosses replicas;
* **replay**: one TorchRL ``LazyTensorStorage`` whose items are ``[R]``: replica r's transitions live
  in column r, and :class:`ReplicaSampler` draws every replica's own uniform indices (its own slice of
  each random draw), so a replica never reads another's data;
* **files**: replica r writes ``<run_dir>/seed<seed + r>/`` with the artifacts of a single run (its
  ``config.yaml`` is that single run's); the checkpoint of all replicas is ``<run_dir>/checkpoint.pt``.

Evaluation runs every replica on the same fixed evaluation episodes as a single run
(``NavigationEnv.repeat_episodes``).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import Sampler

from .accounting import TRAIN_COLUMNS, EpisodeAccounting
from .evaluation import EVAL_COLUMNS, EVAL_EPISODE_COLUMNS
from .tables import CsvTable

__all__ = ["ReplicaRecords", "ReplicaSampler", "build_replica_buffer", "replica_seeds",
           "seed_replica_parameters"]


def replica_seeds(seed: int, num_seeds: int) -> list[int]:
    """The seeds of ``train.num_seeds`` replicas started at ``seed``: ``seed, seed + 1, ...``."""
    return [seed + r for r in range(num_seeds)]


class ReplicaSampler(Sampler):
    """Uniform replay with replacement for R replicas stored as ``[capacity, R]``.

    ``sample(storage, R * B)`` returns the index pair ``(slot [R*B], replica [R*B])``, replica-major:
    rows ``[r*B, (r+1)*B)`` are B uniform slots of replica r's column. One ``randint`` of shape
    ``[R, B]`` draws every replica's indices; row r of it is replica r's alone.
    """

    def __init__(self, replicas: int):
        self.replicas = int(replicas)

    def sample(self, storage, batch_size: int) -> tuple[Any, dict]:
        if len(storage) == 0:
            raise RuntimeError("Cannot sample from an empty storage.")
        R = self.replicas
        if batch_size % R:
            raise ValueError(f"a replay sample of {batch_size} does not split into {R} replicas")
        device = getattr(storage, "device", None)
        slot = torch.randint(len(storage), (R, batch_size // R), generator=storage._rng, device=device)
        replica = torch.arange(R, device=device).repeat_interleave(batch_size // R)
        return (slot.reshape(-1), replica), {}

    def _empty(self) -> None:
        pass

    def dumps(self, path) -> None:
        pass

    def loads(self, path) -> None:
        pass

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, state_dict: dict) -> None:
        return


def build_replica_buffer(buffer_size: int, batch_size: int, replicas: int, device) -> TensorDictReplayBuffer:
    """A replay buffer of ``buffer_size`` transitions per replica; ``sample()`` gives ``[R * batch_size]``
    (replica-major). ``extend`` takes ``[N, R]``: N transitions of every replica."""
    return TensorDictReplayBuffer(storage=LazyTensorStorage(buffer_size, device=device),
                                  sampler=ReplicaSampler(replicas), batch_size=replicas * batch_size)


def seed_replica_parameters(replicated, singles) -> None:
    """Load into ``replicated`` (an algorithm with ``replicas=R``) the initial networks of ``singles`` (R
    single-replica algorithms, replica r's from seed ``seed + r``): each parameter of R*n rows becomes the
    singles' n-row parameters stacked in replica order; coefficients are kept."""
    state = replicated.loss.state_dict()
    parts = [single.loss.state_dict() for single in singles]
    for key, value in state.items():
        if (value.ndim and value.shape[0] == len(singles) * parts[0][key].shape[0]
                and value.shape != parts[0][key].shape):
            state[key] = torch.cat([p[key] for p in parts])
    replicated.loss.load_state_dict(state)


@dataclass
class ReplicaRecords:
    """What one replica writes: its seed, run directory, tables, per-episode accounting and logger."""

    seed: int
    run_dir: Path
    accounting: EpisodeAccounting
    train_table: CsvTable
    eval_table: CsvTable
    eval_episode_table: CsvTable
    logger: Any = None
    logger_skip_through: int = -1  # episodes the logger already holds (set on resume)

    @classmethod
    def create(cls, seed: int, run_dir: Path, scenario, replica, logger=None) -> "ReplicaRecords":
        run_dir = Path(run_dir)
        (run_dir / "trajectories").mkdir(parents=True, exist_ok=True)
        return cls(seed, run_dir, EpisodeAccounting(scenario, replica=replica),
                   CsvTable(run_dir / "train.csv", TRAIN_COLUMNS),
                   CsvTable(run_dir / "eval.csv", EVAL_COLUMNS),
                   CsvTable(run_dir / "eval_episodes.csv", EVAL_EPISODE_COLUMNS), logger)

    def log(self, prefix: str, row: dict) -> None:
        if self.logger is None or row["episode"] <= self.logger_skip_through:
            return  # the logger holds this episode from before a resume (see rewind_logger)
        for k, v in row.items():
            if k != "episode" and isinstance(v, (int, float)):
                self.logger.log_scalar(f"{prefix}/{k}", v, step=int(row["episode"]))
