"""Redraw a run's figures from its files: ``damac-figures run RUN_DIR [RUN_DIR ...]``
(:mod:`torchrl_damac.figures`).

Writes ``reward_curve.png``, ``heatmaps.png`` and ``rollout.gif`` (a greedy episode of the policy in
``checkpoint.pt``) into each run directory, e.g. after a plotting change or for runs made by an
older version. Training state is only read, never written.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

__all__ = ["RUN_FILES", "check_run_dir", "redraw"]

#: what :func:`redraw` reads from a run directory
RUN_FILES = ("config.yaml", "checkpoint.pt")


def check_run_dir(run_dir) -> Path:
    """``run_dir`` as a path, or ``FileNotFoundError`` (one line) if it is no directory or lacks a file of
    :data:`RUN_FILES`."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise FileNotFoundError(f"no run directory {str(run_dir)!r} (from {Path.cwd()})")
    for name in RUN_FILES:
        if not (run_dir / name).exists():
            raise FileNotFoundError(f"{str(run_dir)!r} holds no {name}: "
                                    "not a finished or checkpointed run of damac-train")
    return run_dir


def redraw(run_dir) -> Path:
    """Rebuild the run's Trainer from ``config.yaml`` and ``checkpoint.pt`` and write all its figures
    (whatever ``train.figures`` the run had)."""
    from omegaconf import OmegaConf

    from .config import to_run_config
    from .loop import Trainer

    run_dir = check_run_dir(run_dir)
    cfg = to_run_config(OmegaConf.load(run_dir / "config.yaml"))
    cfg = dataclasses.replace(cfg, train=dataclasses.replace(cfg.train, progress=False, figures="all"))
    trainer = Trainer(cfg, run_dir)
    trainer.load_policy(run_dir / "checkpoint.pt")
    trainer.write_figures()
    return run_dir


if __name__ == "__main__":  # the old entry point: say where it went rather than do nothing
    raise SystemExit(f"python -m {__spec__.name} is now damac-figures run RUN_DIR")
