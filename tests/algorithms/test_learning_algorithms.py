"""Each baseline learns: on the open room the untrained greedy policy never reaches the goal within the
25 steps and earns about -4 (the distance penalty); after a short seeded run the last two evaluations
must average clearly more than the first. DAMAC's own test is tests/train/test_learning.py; the
thresholds below are about half of what these seeds reached when measured (see each case)."""
from __future__ import annotations

import numpy as np
import pytest

from torchrl_damac.algorithms import ALGORITHMS
from torchrl_damac.train import EnvConfig, LoggerConfig, RunConfig, TrainConfig, Trainer

pytestmark = pytest.mark.slow  # each baseline trains 100s of episodes (134-274 s each)

# algorithm: (episodes, env overrides, algo overrides, required rise of the greedy return)
CASES = {
    "mappo": (400, {}, {}, 4.0),  # measured: -4.3 -> 3.7 (last two), success 0.5 at the end
    "maddpg": (400, {}, {"tau": 0.01}, 8.0),  # measured: -4.3 -> 12.7, success 1.0 at the end
    # two agents (the attention critic needs others to attend to): measured -8.6 -> 2.2
    "maac": (400, {"n_agents": 2}, {"tau": 0.01}, 5.0),
    # 2 rollouts: 200 batches, so 200 policy steps (COMA takes one per batch); measured -4.3 -> 2.5
    "coma": (400, {"num_envs": 2}, {"critic_minibatches": 10}, 3.0),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_baseline_learns_to_cross_an_open_room(tmp_path, name):
    episodes, env_kw, algo_kw, rise = CASES[name]
    cfg = RunConfig(
        env=EnvConfig(name="open_room", **{"num_envs": 8, **env_kw}),
        algo=ALGORITHMS[name].config_class(**{"beta": 0.0, **algo_kw}),
        train=TrainConfig(episodes=episodes, batch_size=256, steps_per_update=25, steps_per_batch=5,
                          eval_every=episodes // 10, eval_episodes=8, checkpoint_every=0, progress=False),
        logger=LoggerConfig(backend="none"), seed=0,
    )
    trainer = Trainer(cfg, tmp_path)
    trainer.train()
    evals = trainer.eval_table.read()
    first, last = evals["return"][0], np.mean(evals["return"][-2:])
    assert evals["success"][0] == 0.0
    assert last >= first + rise, f"{name}: greedy evaluation return went from {first:.2f} to {last:.2f}"
