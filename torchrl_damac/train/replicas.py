"""Seeds side by side in one process (``train.num_seeds=R``): R independent replicas of one run, the
training loop's side (the tensor and replay layout is :class:`~torchrl_damac.replica_layout.ReplicaLayout`).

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
  in column r, and :class:`~torchrl_damac.replica_layout.ReplicaSampler` draws every replica's own
  uniform indices (its own slice of each random draw), so a replica never reads another's data; MAAC's
  reward normalisation reads each replica's own column;
* **files**: replica r writes ``<run_dir>/seed<seed + r>/`` with the artifacts of a single run (its
  ``config.yaml`` is that single run's); the checkpoint of all replicas is ``<run_dir>/checkpoint.pt``.

Evaluation runs every replica on the same fixed evaluation episodes as a single run
(``NavigationEnv.repeat_episodes``).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import torch

from ..replica_layout import ReplicaLayout, ReplicaSampler, build_replica_buffer
from .accounting import TRAIN_COLUMNS, EpisodeAccounting
from .evaluation import EVAL_COLUMNS, EVAL_EPISODE_COLUMNS
from .tables import CsvTable

__all__ = ["ReplicaRecords", "ReplicaSampler", "accounting_state", "build_replica_buffer", "build_replicated",
           "load_accounting_state", "replica_records", "replica_seeds", "seed_replica_parameters"]


def replica_seeds(seed: int, num_seeds: int) -> list[int]:
    """The seeds of ``train.num_seeds`` replicas started at ``seed``: ``seed, seed + 1, ...``."""
    return ReplicaLayout(num_seeds).seeds(seed)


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


def build_replicated(build: Callable[..., Any], layout: ReplicaLayout, seed: int):
    """``build(replicas=R)``, an algorithm whose replica r starts from the networks the single run of seed
    ``seed + r`` starts from (``build()`` under ``torch.manual_seed(seed + r)``); the global generator is
    then reset to ``seed``. One replica: ``build(replicas=1)`` as is, on the generator as it stands."""
    algorithm = build(replicas=layout.count)
    if layout.count == 1:
        return algorithm
    singles = []
    for replica_seed in layout.seeds(seed):
        torch.manual_seed(replica_seed)
        singles.append(build())
    seed_replica_parameters(algorithm, singles)
    torch.manual_seed(seed)
    return algorithm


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
    def create(cls, seed: int, run_dir: Path, scenario, replica: int = 0, logger=None) -> "ReplicaRecords":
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


def replica_records(cfg, run_dir: Path, scenario, layout: ReplicaLayout, logger=None) -> list[ReplicaRecords]:
    """Every replica's :class:`ReplicaRecords`: one replica writes into ``run_dir`` with ``logger``; R
    replicas into ``run_dir/seed<k>/``, each with its ``config.yaml`` (the single run of its seed) and its
    logger of ``logger`` (a sequence of R, or ``None``)."""
    run_dir = Path(run_dir)
    if layout.count == 1:
        return [ReplicaRecords.create(cfg.seed, run_dir, scenario, 0, logger)]
    loggers = list(logger) if logger is not None else [None] * layout.count
    records = [ReplicaRecords.create(seed, run_dir / f"seed{seed}", scenario, r, loggers[r])
               for r, seed in enumerate(layout.seeds(cfg.seed))]
    _write_replica_configs(cfg, records)
    return records


def _write_replica_configs(cfg, records: list[ReplicaRecords]) -> None:
    """Each replica's ``config.yaml``: the single run of its seed (``train.num_seeds=1``)."""
    from omegaconf import OmegaConf

    for record in records:
        single = dataclasses.replace(cfg, seed=record.seed, train=dataclasses.replace(cfg.train, num_seeds=1),
                                     resume=None)
        OmegaConf.save(OmegaConf.structured(single), record.run_dir / "config.yaml")


def accounting_state(records: list[ReplicaRecords]) -> dict:
    """The checkpoint's entries for the records' running episode sums: a single run's at the top level (the
    checkpoint of a run without replicas), R replicas' as the list ``replica_accounting``."""
    if len(records) == 1:
        return records[0].accounting.state_dict()
    return {"replica_accounting": [r.accounting.state_dict() for r in records]}


def load_accounting_state(records: list[ReplicaRecords], state: dict) -> None:
    """Restore :func:`accounting_state` from a checkpoint's ``state``."""
    parts = [state] if len(records) == 1 else state["replica_accounting"]
    for record, part in zip(records, parts, strict=True):
        record.accounting.load_state_dict(part)
