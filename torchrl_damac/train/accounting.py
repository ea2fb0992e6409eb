"""Per-episode bookkeeping of the collected batches: the rows of train.csv."""
from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDictBase

from ..analysis.episodes import step_quantities

__all__ = ["EpisodeAccounting", "TRAIN_COLUMNS"]


def _mean(values: list):
    """Mean of one update diagnostic over a batch's updates: a 0-d tensor (no host synchronisation) when
    they are tensors, a float when they are numbers."""
    if all(torch.is_tensor(v) for v in values):
        return torch.stack([v.float() for v in values]).mean(0)  # [] or, with replicas, [R]
    return float(np.mean([float(v) for v in values]))

TRAIN_COLUMNS = ("episode", "env_steps", "updates", "return", "success", "collisions", "lambda",
                 "loss_actor", "loss_qvalue", "td_error", "q_mean", "value_mean", "target_mean",
                 "advantage_abs", "advantage_std", "entropy", "wall_time")
# the update's diagnostics (algorithms.base.update_diagnostics says what each is), averaged over the updates
# of the batch that ended the episode: q_mean is a Q critic's value at the buffer's actions, value_mean a
# state value's (MAPPO), target_mean the critic's regression target; entropy near 0 means the policies have
# collapsed onto one action; advantage_abs and advantage_std give the advantage's scale (its mean is about 0
# by construction)


class EpisodeAccounting:
    """Running per-env sums over the episodes in progress; one row per finished episode.

    Returns are the environment's own rewards (``("next", "agents", "reward")`` of the collected data,
    never a shaped copy), so every algorithm is logged on the same scale.

    Args:
        scenario: the env's scenario (radii, episode length).
        replica: this run's replica index among seeds side by side (``train.num_seeds``; 0 for a single
            run): an update diagnostic that is a ``[R]`` tensor, one value per replica, is read at entry
            ``replica``; 0-d tensors and numbers are every replica's.
    """

    def __init__(self, scenario, replica: int = 0):
        self.scenario = scenario
        self.replica = replica
        self.sums = None  # {quantity: [E]} over the running episodes
        self.last_losses: dict = {}

    def add(self, batch: TensorDictBase, losses: list[dict], counters: dict) -> list[dict]:
        """Add a batch ``[E, T]``; count and return the episodes that ended on its last step."""
        sc = self.scenario
        q = step_quantities(batch, sc.agent_radius, sc.goal_radius)
        sums = {k: v.sum(-1) for k, v in q.items() if k != "at_goal"}  # [E]
        if self.sums is None:
            self.sums = {k: torch.zeros_like(v) for k, v in sums.items()}
        for k, v in sums.items():
            self.sums[k] += v
        if losses:  # kept on the device: read (one host synchronisation) only when an episode ends
            keys = [k for k in losses[0] if k != "gradient_steps"]
            self.last_losses = {k: _mean([d[k] for d in losses if k in d]) for k in keys}
        steps_done = batch.get(("next", "done"))[..., 0]  # [E, T]
        done = steps_done[:, -1]  # episodes end on a batch's last step (lockstep envs)
        early, any_done = torch.stack((steps_done[:, :-1].any(), done.any())).tolist()  # one host sync
        if early:  # e.g. a VMAS scenario that ends its episodes itself
            raise ValueError(
                "an episode ended before the last step of its batch: the training loop runs episodes of a "
                "fixed length (env.max_steps) that end together on a batch's last step; turn off the env's "
                "own end of episode (env=vmas: env.ignore_scenario_done=true)")
        if not any_done:
            return []
        losses_now = {k: float(v[self.replica] if torch.is_tensor(v) and v.ndim else v)
                      for k, v in self.last_losses.items()}
        rows = []
        for e in torch.nonzero(done).flatten().tolist():
            counters["episodes"] += 1
            rows.append({
                "episode": counters["episodes"], "env_steps": counters["env_steps"],
                "updates": counters["updates"],
                "return": float(self.sums["reward"][e]), "success": float(q["at_goal"][e, -1]),
                "collisions": float(self.sums["collisions"][e]),
                "lambda": float(self.sums["lambda"][e] / sc.max_steps) if "lambda" in self.sums else "",
                "wall_time": counters["wall_time"], **losses_now,
            })
        for v in self.sums.values():
            v[done] = 0
        return rows

    def state_dict(self) -> dict:  # last_losses: floats or 0-d tensors
        return {"accum": self.sums, "last_losses": self.last_losses}

    def load_state_dict(self, state: dict) -> None:
        self.sums, self.last_losses = state["accum"], state["last_losses"]
