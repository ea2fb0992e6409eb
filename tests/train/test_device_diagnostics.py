"""Updates leave their diagnostics on the device (no host synchronisation per update); the Trainer reads
them once per logged episode, into the same floats train.csv always had."""
from __future__ import annotations

import csv
import math

import pytest
import torch
from hydra import compose, initialize_config_module

from torchrl_damac.train import Trainer
from torchrl_damac.train.app import to_run_config
from torchrl_damac.train.config import register_configs

pytestmark = pytest.mark.slow  # trains each algorithm through the app (9-13 s each)

TINY = ["env.num_envs=2", "env.max_steps=20", "train.eval_every=0", "train.eval_episodes=2",
        "train.batch_size=16", "train.buffer_size=1000", "train.steps_per_update=10",
        "train.checkpoint_every=0", "train.progress=false", "logger=none", "train.episodes=4"]


@pytest.mark.parametrize("algo", ["damac", "maac", "maddpg", "coma", "mappo"])
def test_update_diagnostics_are_device_tensors_and_logged_as_floats(tmp_path, algo):
    register_configs()
    with initialize_config_module(config_module="torchrl_damac.conf", version_base="1.3"):
        cfg = to_run_config(compose(config_name="config", overrides=[f"algo={algo}", *TINY]))
    trainer = Trainer(cfg, tmp_path)
    seen = []
    learn = trainer._learn_on_policy if trainer.algorithm.on_policy else trainer._learn_off_policy

    def recording(batch):
        out = learn(batch)
        seen.extend(out)
        return out

    if trainer.algorithm.on_policy:
        trainer._learn_on_policy = recording
    else:
        trainer._learn_off_policy = recording
    trainer.train()
    assert seen, "no update ran"
    for out in seen:
        for key in ("loss_actor", "loss_qvalue"):
            assert torch.is_tensor(out[key]) and out[key].ndim == 0 and not out[key].requires_grad, key
    with (tmp_path / "train.csv").open() as f:
        rows = list(csv.DictReader(f))
    logged = [float(r["loss_qvalue"]) for r in rows if r["loss_qvalue"]]
    assert logged and all(math.isfinite(v) for v in logged)
