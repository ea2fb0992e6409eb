"""The Quick start's files at its end: ``checkpoint.pt`` with the replay buffer full of what 1600 episodes
leave, and ``policy.pt``. ``python -m benchmarks.ad_hoc.quick_start_sizes [OUT_DIR]``

A Trainer of ``method=damac_quick`` collects one batch of whole episodes with its random initial policy and
stores it over and over until the buffer holds ``train.episodes x max_steps`` transitions (the contents do
not change a checkpoint's size, their count does), then writes both files and prints their sizes.
"""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import torch
from hydra import compose, initialize_config_module
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_damac.train import Trainer
from torchrl_damac.train.config import register_configs, to_run_config
from torchrl_damac.train.policy import POLICY_FILE, save_policy


def main(out: Path) -> None:
    register_configs()
    with initialize_config_module(config_module="torchrl_damac.conf", version_base="1.3"):
        cfg = to_run_config(compose(config_name="config",
                                    overrides=["method=damac_quick", "logger=none", "train.progress=false"]))
    trainer = Trainer(cfg, out)
    steps = trainer.scenario.max_steps
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        batch = trainer.env.rollout(steps, trainer.actor, break_when_any_done=False)  # [num_envs, steps]
    target = cfg.train.episodes * steps
    while len(trainer.buffer) < target:
        trainer._store(batch)
    print(f"replay buffer: {len(trainer.buffer)} transitions ({cfg.train.episodes} episodes x {steps} steps)")
    for path in (trainer.save_checkpoint(), save_policy(trainer.actor, cfg, out / POLICY_FILE)):
        print(f"{path.name}: {path.stat().st_size / 2**20:.2f} MiB")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp()))
