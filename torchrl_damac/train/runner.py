"""One training run from a :class:`~torchrl_damac.train.config.RunConfig`: its logger, its banner, its
resume, its run directory (plain Python: the Hydra app calls :func:`run` once it has a validated config)."""
from __future__ import annotations

import sys
from pathlib import Path

from .resume import COMPLETE, resume_status

__all__ = ["copy_history_until", "logger_name", "make_logger", "run", "with_values"]


def run(cfg, run_dir, callbacks=()) -> dict:
    """Train from a :class:`RunConfig` into ``run_dir`` (resuming if ``cfg.resume`` is set; a snapshot,
    ``<run>/checkpoints/*.pt``, continues into ``run_dir``, its history up to the snapshot copied first).
    ``callbacks``: :class:`~torchrl_damac.train.callbacks.Callback` instances besides ``train.callbacks``."""
    import dataclasses

    from omegaconf import OmegaConf

    from .checkpoints import is_snapshot, run_dir_of
    from .config import check_runnable
    from .loop import Trainer
    from .resume import snapshot_target_refusal

    run_dir = Path(run_dir)
    check_runnable(cfg)
    snapshot = bool(cfg.resume) and is_snapshot(cfg.resume)
    refusal = snapshot_target_refusal(cfg.resume, run_dir)
    if refusal:
        raise ValueError(refusal)
    status = resume_status(cfg)
    if cfg.resume:
        if not snapshot:
            run_dir = run_dir_of(cfg.resume)
        if status not in (None, COMPLETE):
            print(f"damac-train: {status}", file=sys.stderr)
            return {}
    if status == COMPLETE and not snapshot:  # killed after its last checkpoint: write the end-of-run files
        trainer = Trainer(dataclasses.replace(cfg, resume=None), run_dir, callbacks=callbacks)
        trainer.load_checkpoint(cfg.resume)
        print(f"damac-train: {run_dir} holds all {trainer.counters['episodes']} episodes but not its "
              "end-of-run files: writing them", file=sys.stderr)
        trainer.finish()
        return {}
    run_dir.mkdir(parents=True, exist_ok=True)
    if snapshot:
        episode = copy_history_until(cfg, Path(cfg.resume), run_dir)
        print(f"damac-train: continuing {cfg.resume} (episode {episode}) in {run_dir}; "
              f"{run_dir_of(cfg.resume)} is left as it is", file=sys.stderr)
    OmegaConf.save(OmegaConf.structured(cfg),
                   run_dir / ("config_resumed.yaml" if cfg.resume and not snapshot else "config.yaml"))
    if cfg.train.num_seeds == 1:
        logger = make_logger(cfg, run_dir)
        loggers = [logger]
    else:  # one logger per replica, in its seed<k>/ directory
        from .replicas import replica_seeds

        seeds = replica_seeds(cfg.seed, cfg.train.num_seeds)
        loggers = [make_logger(dataclasses.replace(cfg, seed=k), run_dir / f"seed{k}") for k in seeds]
        logger = None if all(lg is None for lg in loggers) else loggers
    trainer = Trainer(dataclasses.replace(cfg, resume=None), run_dir, logger=logger, callbacks=callbacks)
    d = trainer.algorithm.describe()
    print(f"{d['algorithm']} ({d['learns']}, {d['loss']}, networks {d['networks']}; lambda: {d['lambda']}, "
          f"beta={d['beta']}; {with_values(d['schedule'], cfg)})")
    if cfg.resume:
        trainer.load_checkpoint(cfg.resume)
        if snapshot and trainer.buffer is not None:
            print("damac-train: the replay buffer starts empty (only checkpoint.pt holds it): this run is "
                  "not the unbroken run's continuation", file=sys.stderr)
    try:
        result = trainer.train()
    finally:
        for lg in loggers:
            _close_logger(cfg.logger.backend, lg)
    where = "" if cfg.train.num_seeds == 1 else (
        f" (one seed<k>/ per seed; checkpoint.pt of all {cfg.train.num_seeds} here)")
    figures = {"all": "   curve: reward_curve.png   heatmaps: heatmaps.png   rollout.gif",
               "rollout": "   rollout.gif", "none": ""}[cfg.train.figures]
    print(f"run directory: {run_dir.resolve()}{where}\n"
          f"  metrics: train.csv, eval.csv{figures}   checkpoint: checkpoint.pt   policy: policy.pt")
    return result


def copy_history_until(cfg, snapshot: Path, run_dir: Path) -> int:
    """Start ``run_dir`` with what the run that took ``snapshot`` wrote up to it: its tables (the Trainer's
    resume truncates them to the snapshot's episode), evaluation trajectories, CSV logger files and best
    snapshot, per seed for ``train.num_seeds > 1``; the source is only read. Returns the episode."""
    import json
    import shutil

    from .checkpoints import BEST_INFO, BEST_POLICY, BEST_SNAPSHOT, SNAPSHOT_DIR, read_checkpoint, run_dir_of
    from .replicas import replica_seeds

    source = run_dir_of(snapshot)
    episode = int(read_checkpoint(snapshot, mmap=True)["counters"]["episodes"])
    seeds = replica_seeds(cfg.seed, cfg.train.num_seeds)
    subdirs = [""] if cfg.train.num_seeds == 1 else [f"seed{k}" for k in seeds]
    for sub in subdirs:
        src, dst = source / sub, run_dir / sub
        (dst / "trajectories").mkdir(parents=True, exist_ok=True)
        for name in ("train.csv", "eval.csv", "eval_episodes.csv"):
            if (src / name).exists():
                shutil.copyfile(src / name, dst / name)
        for path in sorted((src / "trajectories").glob("eval_*.npy")):
            if int(path.stem.split("_")[1]) <= episode:
                shutil.copyfile(path, dst / "trajectories" / path.name)
        if cfg.logger.backend == "csv" and (src / "torchrl_logs").is_dir():  # rewound to the episode on load
            shutil.copytree(src / "torchrl_logs", dst / "torchrl_logs", dirs_exist_ok=True)
    best = source / SNAPSHOT_DIR / BEST_INFO
    if best.exists() and json.loads(best.read_text())["episode"] <= episode:
        (run_dir / SNAPSHOT_DIR).mkdir(exist_ok=True)
        for name in (BEST_SNAPSHOT, BEST_POLICY, BEST_INFO):
            if (source / SNAPSHOT_DIR / name).exists():
                shutil.copyfile(source / SNAPSHOT_DIR / name, run_dir / SNAPSHOT_DIR / name)
    (run_dir / "resumed_from.json").write_text(json.dumps({"snapshot": str(Path(snapshot).resolve()),
                                                           "episode": episode}) + "\n")
    return episode


def _close_logger(backend: str, logger) -> None:
    """End what a logger keeps open: the wandb run, TensorBoard's event file (flushed), the MLflow run."""
    if logger is None:
        return
    if backend == "wandb":
        logger.experiment.finish()
    elif backend == "tensorboard":
        logger.experiment.close()
    elif backend == "mlflow":
        import mlflow

        mlflow.end_run()


def with_values(text: str, cfg) -> str:
    """``text`` with every config key it names (``train.updates_per_cycle``, ``env.num_envs``...) replaced
    by the key's value in ``cfg``: the banner prints what the run does, not where to set it."""
    import re

    def value(match):
        node = cfg
        for part in match.group(0).split("."):
            if not hasattr(node, part):
                return match.group(0)
            node = getattr(node, part)
        return str(node)

    return re.sub(r"\b(?:train|env|algo|logger)\.[A-Za-z_]+\b", value, text)


def make_logger(cfg, run_dir: Path):
    """The TorchRL logger the config asks for (``None`` for ``logger=none``), under ``run_dir``.

    ``csv`` is TorchRL's ``CSVLogger`` in ``torchrl_logs/`` (videos as ``.pt`` tensors: get_logger's CSV
    logger writes MP4, which needs torchcodec); ``wandb`` a ``WandbLogger`` whose run id is kept in
    ``wandb_id.txt`` (one wandb run per run directory, continued on resume); ``tensorboard`` and ``mlflow``
    come from ``torchrl.record.loggers.get_logger`` (event files in ``torchrl_logs/<name>/``, an MLflow file
    store in ``mlruns/``)."""
    from torchrl.record.loggers import CSVLogger, WandbLogger, get_logger

    name = logger_name(cfg, run_dir)
    backend = cfg.logger.backend
    if backend == "csv":
        return CSVLogger(exp_name=name, log_dir=str(run_dir / "torchrl_logs"))
    if backend == "wandb":
        id_file = run_dir / "wandb_id.txt"
        if not id_file.exists():
            import uuid

            id_file.write_text(uuid.uuid4().hex[:12])
        return WandbLogger(exp_name=name, offline=cfg.logger.offline, save_dir=str(run_dir),
                           project=cfg.logger.project, id=id_file.read_text().strip())
    if backend == "tensorboard":
        return get_logger("tensorboard", str(run_dir / "torchrl_logs"), name)
    if backend == "mlflow":
        return get_logger("mlflow", str(run_dir / "mlruns"), name)
    return None


def logger_name(cfg, run_dir: Path) -> str:
    """The logger's experiment name: the one the run directory's ``torchrl_logs/`` already holds, if it holds
    one (a resumed or restarted run continues its own experiment), else one from the run's settings."""
    logs = Path(run_dir) / "torchrl_logs"
    existing = [p.name for p in logs.iterdir() if p.is_dir()] if logs.is_dir() else []
    if len(existing) == 1:
        return existing[0]
    return f"{cfg.algo.name}_{cfg.env.name}_beta{cfg.algo.beta}_seed{cfg.seed}"
