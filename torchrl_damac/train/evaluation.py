"""Greedy evaluation on fixed seeds, the same for every algorithm: metrics, heatmap positions, the GIF."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ..analysis.episodes import step_quantities
from ..analysis.video import episode_frames, write_gif

__all__ = ["EVAL_COLUMNS", "EVAL_EPISODE_COLUMNS", "episode_track", "evaluation_metrics",
           "evaluation_summary", "greedy_rollout", "write_rollout_gif"]

EVAL_COLUMNS = ("episode", "env_steps", "updates", "return", "return_std", "success", "collisions", "lambda")
#: ``eval_episodes.csv``: one row per greedy episode of every evaluation (what eval.csv averages)
EVAL_EPISODE_COLUMNS = ("episode", "env_steps", "eval_episode", "return", "success", "collisions")


@torch.no_grad()
def greedy_rollout(env, policy, steps: int, seed: int) -> TensorDictBase:
    """One greedy (argmax) episode per evaluation env from the fixed ``seed``: a ``[E, steps]`` rollout.

    Our envs draw from their own generator; VMAS's envs share one random state, so there the evaluation
    runs on a copy of it and leaves the training env's episodes as they were
    (:func:`~torchrl_damac.integrations.vmas_task.keep_vmas_stream`)."""
    from .builders import is_vmas, separate_episode_stream

    with separate_episode_stream(is_vmas(env)), set_exploration_type(ExplorationType.DETERMINISTIC):
        env.set_seed(seed)
        return env.rollout(steps, policy, break_when_any_done=False)


def evaluation_metrics(data: TensorDictBase, scenario, counters: dict) -> dict:
    """The eval.csv row of a greedy rollout ``[E, T]``: mean return (its std over episodes), success
    (agents at their goal at the end), collisions per episode, mean lambda."""
    return evaluation_summary(data, scenario, counters)[0]


def evaluation_summary(data: TensorDictBase, scenario, counters: dict) -> tuple[dict, list[dict]]:
    """``(eval.csv row, eval_episodes.csv rows)`` of a greedy rollout ``[E, T]``: the row averages the
    ``E`` per-episode rows (return summed over agents and steps, success = fraction of agents at their
    goal at the end, collisions)."""
    q = step_quantities(data, scenario.agent_radius, scenario.goal_radius)
    returns = q["reward"].sum(-1)  # [E]
    success = q["at_goal"][:, -1]  # share of agents at their goal at the end, [E]
    collisions = q["collisions"].sum(-1)  # [E]
    episodes = [{"episode": counters["episodes"], "env_steps": counters["env_steps"], "eval_episode": k,
                 "return": float(returns[k]), "success": float(success[k]),
                 "collisions": float(collisions[k])}
                for k in range(returns.shape[0])]
    return {
        "episode": counters["episodes"], "env_steps": counters["env_steps"], "updates": counters["updates"],
        "return": float(returns.mean()), "return_std": float(returns.std()) if returns.numel() > 1 else 0.0,
        "success": float(q["at_goal"][:, -1].mean()), "collisions": float(q["collisions"].sum(-1).mean()),
        "lambda": float(q["lambda"].mean()) if "lambda" in q else "",
    }, episodes


def episode_track(episode: TensorDictBase) -> tuple[np.ndarray, np.ndarray]:
    """Positions and goals ``[T + 1, n, 2]`` (numpy) of one episode's transitions ``[T]``: entry 0 the
    start, entry ``t`` after step ``t`` (what :func:`~torchrl_damac.analysis.video.episode_frames`
    draws)."""
    positions = torch.cat((episode.get(("agents", "position"))[:1],
                           episode.get(("next", "agents", "position"))))
    goals = torch.cat((episode.get(("agents", "goal"))[:1], episode.get(("agents", "goal"))))
    return positions.cpu().numpy(), goals.cpu().numpy()


def write_rollout_gif(scenario, data: TensorDictBase, path: Path, frames: int = 100) -> Path:
    """A GIF of the first episode of a rollout ``[E, T]``, about ``frames`` frames."""
    first = data[0]  # [T]
    images = episode_frames(scenario, *episode_track(first), every=max(1, first.shape[0] // frames))
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.partial{path.suffix}")  # a kill mid-write leaves no half GIF
    write_gif(images, tmp)
    os.replace(tmp, path)
    return path


def heatmap_positions(data: TensorDictBase, episodes: int) -> np.ndarray:
    """Positions ``[min(episodes, E), T, n, 2]`` of a rollout's first episodes, for the heatmaps."""
    return data.get(("next", "agents", "position"))[: min(episodes, data.shape[0])].cpu().numpy()
