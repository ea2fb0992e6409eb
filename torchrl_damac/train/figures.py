"""Redraw a run's figures from its files: ``python -m torchrl_damac.train.figures RUN_DIR [RUN_DIR ...]``.

Writes ``reward_curve.png``, ``heatmaps.png`` and ``rollout.gif`` (a greedy episode of the policy in
``checkpoint.pt``) into each run directory, e.g. after a plotting change or for runs made by an
older version. Training state is only read, never written.
"""
from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

__all__ = ["redraw", "main"]


def redraw(run_dir) -> Path:
    """Rebuild the run's Trainer from ``config.yaml`` and ``checkpoint.pt`` and write all its figures
    (whatever ``train.figures`` the run had)."""
    from omegaconf import OmegaConf

    from .config import to_run_config
    from .loop import Trainer

    run_dir = Path(run_dir)
    for name in ("config.yaml", "checkpoint.pt"):
        if not (run_dir / name).exists():
            raise FileNotFoundError(f"{run_dir} holds no {name}: "
                                    "not a finished or checkpointed run of damac-train")
    cfg = to_run_config(OmegaConf.load(run_dir / "config.yaml"))
    cfg = dataclasses.replace(cfg, train=dataclasses.replace(cfg.train, progress=False, figures="all"))
    trainer = Trainer(cfg, run_dir)
    trainer.load_policy(run_dir / "checkpoint.pt")
    trainer.write_figures()
    return run_dir


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dirs", nargs="+", help="run directories of damac-train")
    for run_dir in parser.parse_args(argv).run_dirs:
        print(f"figures written to {redraw(run_dir).resolve()}")


if __name__ == "__main__":
    main()
