"""DAMAC learns: on one agent crossing an open room, greedy evaluation return rises clearly.

"Clearly" here: the untrained greedy policy never reaches the goal within the 25 steps and earns
the distance penalty only (about -4); after 400 episodes (10k env steps, ~1.5k gradient steps,
seeded) the last two evaluations must average at least 5 return points more than the first and
at least one evaluation episode in four must end at the goal. Measured with this seed: -4.3 before,
4.2 to 5.0 after, success 0.375 to 0.5.
"""
from __future__ import annotations

import numpy as np
import pytest

from torchrl_damac.algorithms import DamacConfig
from torchrl_damac.train import EnvConfig, LoggerConfig, RunConfig, TrainConfig, Trainer

pytestmark = pytest.mark.slow  # DAMAC trains 400 episodes (113 s)


def test_damac_learns_to_cross_an_open_room(tmp_path):
    cfg = RunConfig(
        env=EnvConfig(name="open_room", num_envs=8),
        algo=DamacConfig(beta=1.0, tau=0.01),
        train=TrainConfig(episodes=400, batch_size=256, steps_per_update=25, steps_per_batch=5, eval_every=40,
                          eval_episodes=8, checkpoint_every=0, progress=False),
        logger=LoggerConfig(backend="none"),
        seed=0,
    )
    trainer = Trainer(cfg, tmp_path)
    trainer.train()
    evals = trainer.eval_table.read()
    first, last = evals["return"][0], np.mean(evals["return"][-2:])
    assert evals["success"][0] == 0.0
    assert last >= first + 5.0, f"evaluation return went from {first:.2f} to {last:.2f}"
    assert np.max(evals["success"][-2:]) >= 0.25
