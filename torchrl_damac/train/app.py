"""The Hydra app: ``damac-train`` / ``python -m torchrl_damac.train``.

Hydra composes ``conf/`` (shipped inside the package as ``torchrl_damac.conf``), this module turns the
result into a :class:`RunConfig`, validates it, builds a TorchRL logger and hands both to the plain
Python :class:`Trainer`. Examples::

    damac-train                                    # DAMAC on Bottleneck, the quick budget
    damac-train env=crossing_corridor experiment=paper seed=3
    damac-train algo.beta=0 train.episodes=200 logger=wandb
    damac-train -m seed=0,1,2 algo.beta=0,1        # a sweep (hydra/launcher=submitit_slurm_cpu on SLURM)
    damac-train resume=outputs/bottleneck/damac_beta1.0/seed0/<date>
"""
from __future__ import annotations

import sys
from pathlib import Path

__all__ = ["main", "resumed_config", "run", "to_run_config"]


def to_run_config(dict_config):
    """A composed Hydra/OmegaConf config -> :class:`RunConfig` (typed, then validated)."""
    from omegaconf import OmegaConf

    from .config import RunConfig

    cfg = OmegaConf.to_object(dict_config)
    if not isinstance(cfg, RunConfig):  # composed without the schema (a user's own config)
        cfg = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(RunConfig), dict_config))
    return cfg.validate()


def make_logger(cfg, run_dir: Path):
    """The TorchRL logger the config asks for (``None`` for ``logger=none``)."""
    from torchrl.record.loggers import CSVLogger, WandbLogger

    name = f"{cfg.algo.name}_{cfg.env.name}_beta{cfg.algo.beta}_seed{cfg.seed}"
    if cfg.logger.backend == "csv":
        return CSVLogger(exp_name=name, log_dir=str(run_dir / "torchrl_logs"))
    if cfg.logger.backend == "wandb":
        return WandbLogger(exp_name=name, offline=cfg.logger.offline, save_dir=str(run_dir), project=cfg.logger.project)
    return None


def run(cfg, run_dir) -> dict:
    """Train from a :class:`RunConfig` into ``run_dir`` (resuming if ``cfg.resume`` is set)."""
    import dataclasses

    from omegaconf import OmegaConf

    from .loop import Trainer

    run_dir = Path(run_dir)
    if cfg.resume:
        resumed = Path(cfg.resume)
        run_dir = resumed if resumed.is_dir() else resumed.parent
    run_dir.mkdir(parents=True, exist_ok=True)
    OmegaConf.save(OmegaConf.structured(cfg), run_dir / ("config_resumed.yaml" if cfg.resume else "config.yaml"))
    logger = make_logger(cfg, run_dir)
    trainer = Trainer(dataclasses.replace(cfg, resume=None), run_dir, logger=logger)
    if cfg.resume:
        trainer.load_checkpoint(cfg.resume)
    try:
        result = trainer.train()
    finally:
        if cfg.logger.backend == "wandb" and logger is not None:
            logger.experiment.finish()
    print(f"run directory: {run_dir.resolve()}\n  metrics: train.csv, eval.csv   curve: reward_curve.png   "
          f"heatmaps: heatmaps.png   checkpoint: checkpoint.pt")
    return result


def resumed_config(resume: str, overrides=()):
    """The config of the run at ``resume`` (its ``config.yaml``) with explicit ``key=value`` overrides on top.

    A resumed run keeps its own settings: only what the command line names changes (for example
    ``train.episodes=800`` to extend it).
    """
    from omegaconf import OmegaConf

    path = Path(resume)
    run_dir = path if path.is_dir() else path.parent
    saved = run_dir / "config.yaml"
    if not saved.exists():
        raise ValueError(f"resume={resume!r}: {saved} does not exist; point resume at a run directory of damac-train")
    cfg = OmegaConf.load(saved)
    extra = [o.lstrip("+") for o in overrides if not o.startswith(("resume=", "hydra.", "hydra/", "experiment="))]
    cfg = OmegaConf.merge(cfg, OmegaConf.from_dotlist(extra))
    cfg.resume = str(resume)
    return to_run_config(cfg)


def _hydra_entry(dict_config) -> None:
    from hydra.core.hydra_config import HydraConfig

    try:
        if dict_config.get("resume"):
            cfg = resumed_config(dict_config.resume, HydraConfig.get().overrides.task)
        else:
            cfg = to_run_config(dict_config)
    except ValueError as err:
        print(f"damac-train: {err}", file=sys.stderr)
        sys.exit(2)
    run(cfg, HydraConfig.get().runtime.output_dir)


def main() -> None:
    """Console entry point."""
    import hydra

    from .config import register_configs

    register_configs()
    hydra.main(version_base="1.3", config_path="pkg://torchrl_damac.conf", config_name="config")(_hydra_entry)()


if __name__ == "__main__":
    main()
