"""One training run from a :class:`~torchrl_damac.train.config.RunConfig`: its logger, its banner, its
resume, its run directory (plain Python: the Hydra app calls :func:`run` once it has a validated config)."""
from __future__ import annotations

import sys
from pathlib import Path

from .resume import COMPLETE, resume_status

__all__ = ["logger_name", "make_logger", "run", "with_values"]


def run(cfg, run_dir) -> dict:
    """Train from a :class:`RunConfig` into ``run_dir`` (resuming if ``cfg.resume`` is set)."""
    import dataclasses

    from omegaconf import OmegaConf

    from .loop import Trainer

    run_dir = Path(run_dir)
    status = resume_status(cfg)
    if cfg.resume:
        resumed = Path(cfg.resume)
        run_dir = resumed if resumed.is_dir() else resumed.parent
        if status not in (None, COMPLETE):
            print(f"damac-train: {status}", file=sys.stderr)
            return {}
    if status == COMPLETE:  # killed after its last checkpoint: write what the end of the run writes
        trainer = Trainer(dataclasses.replace(cfg, resume=None), run_dir)
        trainer.load_checkpoint(cfg.resume)
        print(f"damac-train: {run_dir} holds all {trainer.counters['episodes']} episodes but not its "
              "end-of-run files: writing them", file=sys.stderr)
        trainer.finish()
        return {}
    run_dir.mkdir(parents=True, exist_ok=True)
    OmegaConf.save(OmegaConf.structured(cfg),
                   run_dir / ("config_resumed.yaml" if cfg.resume else "config.yaml"))
    if cfg.train.num_seeds == 1:
        logger = make_logger(cfg, run_dir)
        loggers = [logger]
    else:  # one logger per replica, in its seed<k>/ directory
        from .replicas import replica_seeds

        seeds = replica_seeds(cfg.seed, cfg.train.num_seeds)
        loggers = [make_logger(dataclasses.replace(cfg, seed=k), run_dir / f"seed{k}") for k in seeds]
        logger = None if all(lg is None for lg in loggers) else loggers
    trainer = Trainer(dataclasses.replace(cfg, resume=None), run_dir, logger=logger)
    d = trainer.algorithm.describe()
    print(f"{d['algorithm']} ({d['learns']}, {d['loss']}, networks {d['networks']}; lambda: {d['lambda']}, "
          f"beta={d['beta']}; {with_values(d['schedule'], cfg)})")
    if cfg.resume:
        trainer.load_checkpoint(cfg.resume)
    try:
        result = trainer.train()
    finally:
        if cfg.logger.backend == "wandb":
            for lg in loggers:
                if lg is not None:
                    lg.experiment.finish()
    where = "" if cfg.train.num_seeds == 1 else (
        f" (one seed<k>/ per seed; checkpoint.pt of all {cfg.train.num_seeds} here)")
    figures = {"all": "   curve: reward_curve.png   heatmaps: heatmaps.png   rollout.gif",
               "rollout": "   rollout.gif", "none": ""}[cfg.train.figures]
    print(f"run directory: {run_dir.resolve()}{where}\n"
          f"  metrics: train.csv, eval.csv{figures}   checkpoint: checkpoint.pt")
    return result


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
    """The TorchRL logger the config asks for (``None`` for ``logger=none``)."""
    from torchrl.record.loggers import CSVLogger, WandbLogger

    name = logger_name(cfg, run_dir)
    if cfg.logger.backend == "csv":
        return CSVLogger(exp_name=name, log_dir=str(run_dir / "torchrl_logs"))
    if cfg.logger.backend == "wandb":
        id_file = run_dir / "wandb_id.txt"  # one wandb run per run directory, continued on resume
        if not id_file.exists():
            import uuid

            id_file.write_text(uuid.uuid4().hex[:12])
        return WandbLogger(exp_name=name, offline=cfg.logger.offline, save_dir=str(run_dir),
                           project=cfg.logger.project, id=id_file.read_text().strip())
    return None


def logger_name(cfg, run_dir: Path) -> str:
    """The logger's experiment name: the one the run directory's ``torchrl_logs/`` already holds, if it holds
    one (a resumed or restarted run continues its own experiment), else one from the run's settings."""
    logs = Path(run_dir) / "torchrl_logs"
    existing = [p.name for p in logs.iterdir() if p.is_dir()] if logs.is_dir() else []
    if len(existing) == 1:
        return existing[0]
    return f"{cfg.algo.name}_{cfg.env.name}_beta{cfg.algo.beta}_seed{cfg.seed}"
