"""Where a trained run's policies stand: entropy, action shares and final goal distances, greedy.

Loads ``RUN/checkpoint.pt`` and plays the run's evaluation episodes (its fixed evaluation seeds)
with greedy actions, then prints for each run:

* the stochastic policies' mean and median entropy over the visited states (``ln 5 = 1.61`` is
  uniform; near 0 means the policy has collapsed onto one action), and the share of states where one
  action has probability > 0.99;
* the mean probability of each action ``[no-op, -x, +x, -y, +y]`` over the visited states;
* the mean final distance to the goal, the share of agents within the goal radius at the end, and
  how many agents end pressed against a wall (within an agent radius plus 0.01 of one);
* on one stochastic rollout of the training envs (what the actor loss sees), the mean ``|A_i|`` of
  the counterfactual advantage and the mean ``beta * lambda_i``: eq. 3 weights ``log pi`` by their
  sum, so when the second dwarfs the first the policy gradient is mostly the lambda term.

Usage: ``python -m benchmarks.ad_hoc.policy_diagnosis RUN [RUN ...]``.
"""
from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path

import torch
from omegaconf import OmegaConf
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_damac.train import Trainer
from torchrl_damac.train.app import to_run_config

ACTIONS = ("no-op", "-x", "+x", "-y", "+y")


def wall_gap(position: torch.Tensor, walls: torch.Tensor) -> torch.Tensor:
    """Distance ``[...]`` from each point ``[..., 2]`` to the nearest wall box ``[W, 4]`` (x0, y0, x1, y1)."""
    p = position.unsqueeze(-2)  # [..., 1, 2]
    lo, hi = walls[:, :2], walls[:, 2:]  # [W, 2]
    outside = (lo - p).clamp_min(0) + (p - hi).clamp_min(0)  # per-axis distance outside each box
    return outside.norm(dim=-1).min(-1).values


@torch.no_grad()
def diagnose(run: Path) -> dict:
    cfg = to_run_config(OmegaConf.load(run / "config.yaml"))
    trainer = Trainer(cfg, tempfile.mkdtemp(prefix="diagnosis_"))
    trainer.load_checkpoint(run / "checkpoint.pt")
    env, scenario = trainer.eval_env, trainer.scenario
    env.set_seed(cfg.train.eval_seed)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        data = env.rollout(scenario.max_steps, trainer.actor, break_when_any_done=False)
    probs = trainer.actor.get_dist(data.select(("agents", "observation"))).probs  # [E, T, n, A]
    entropy = -(probs * probs.clamp_min(1e-30).log()).sum(-1)  # [E, T, n]
    final = data.get(("next", "agents", "position"))[:, -1]  # [E, n, 2]
    distance = (final - data.get(("agents", "goal"))[:, -1]).norm(dim=-1)  # [E, n]
    walls = torch.as_tensor(scenario.walls, dtype=final.dtype)
    with set_exploration_type(ExplorationType.RANDOM):
        collected = trainer.env.rollout(scenario.max_steps, trainer.actor, break_when_any_done=False)
    _, actor_meta = trainer.loss.actor_loss(collected.reshape(-1))
    lambda_ = collected.get(("next", "agents", "lambda"))
    return {
        "episodes": trainer.counters["episodes"],
        "entropy_mean": float(entropy.mean()), "entropy_median": float(entropy.median()),
        "deterministic_share": float((probs.max(-1).values > 0.99).float().mean()),
        "action_shares": probs.mean((0, 1, 2)).tolist(),
        "final_distance": float(distance.mean()),
        "at_goal": float((distance < scenario.goal_radius).float().mean()),
        "at_wall": float((wall_gap(final, walls) < scenario.agent_radius + 0.01).float().mean()),
        "advantage": float(actor_meta["advantage"].abs().mean()),
        "lambda_term": float(trainer.loss.beta * lambda_.mean()),
    }


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+")
    args = parser.parse_args(argv)
    for run in args.runs:
        missing = [name for name in ("config.yaml", "checkpoint.pt") if not (run / name).is_file()]
        if missing:
            parser.error(f"{run} is not a finished run directory of the training app: "
                         f"it has no {' or '.join(missing)}")
    torch.set_num_threads(1)
    print(f"| run | episodes | entropy mean / median (uniform {math.log(5):.2f}) | p_max > 0.99 | "
          + " | ".join(f"p({a})" for a in ACTIONS) + " | final distance | at goal | against a wall "
          "| mean abs(A) | mean beta lambda |")
    print("|---|---|---|---|" + "---|" * len(ACTIONS) + "---|---|---|---|---|")
    for run in args.runs:
        d = diagnose(run)
        print(f"| {run.name} | {d['episodes']} | {d['entropy_mean']:.2g} / {d['entropy_median']:.2g} "
              f"| {d['deterministic_share']:.0%} | " + " | ".join(f"{p:.2f}" for p in d["action_shares"])
              + f" | {d['final_distance']:.2f} | {d['at_goal']:.0%} | {d['at_wall']:.0%} "
              f"| {d['advantage']:.3f} | {d['lambda_term']:.2f} |")


if __name__ == "__main__":
    main()
