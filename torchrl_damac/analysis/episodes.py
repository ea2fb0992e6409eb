"""Per-step quantities of collected navigation data, vectorised over envs and steps.

The paper reports an episode's return summed over agents and steps; success is the share of agents
at their goal at the episode's last step; collisions count agent pairs closer than two radii.
"""
from __future__ import annotations

import torch
from tensordict import TensorDictBase

__all__ = ["step_quantities"]


def step_quantities(data: TensorDictBase, agent_radius: float, goal_radius: float) -> dict[str, torch.Tensor]:
    """Team reward, colliding pairs, agents at goal and mean lambda of every step.

    Args:
        data: collected transitions ``[*S]`` with ``("next", "agents", "reward")`` ``[*S, n, 1]``,
            ``("next", "agents", "position")`` and ``("agents", "goal")`` ``[*S, n, 2]``, and
            optionally ``("agents", "lambda")`` ``[*S, n, 1]``.

    Returns:
        ``reward`` (sum over agents), ``collisions`` (pairs i < j in contact), ``at_goal`` (share of
        agents within ``goal_radius`` of their goal) and ``lambda`` (mean over agents), each ``[*S]``.
    """
    pos = data.get(("next", "agents", "position"))
    goal = data.get(("agents", "goal"))
    pair = torch.cdist(pos, pos)  # [*S, n, n]
    n = pos.shape[-2]
    upper = torch.triu(torch.ones(n, n, dtype=torch.bool, device=pos.device), diagonal=1)
    out = {
        "reward": data.get(("next", "agents", "reward")).sum((-2, -1)),
        "collisions": ((pair < 2 * agent_radius) & upper).sum((-2, -1)).to(pos.dtype),
        "at_goal": ((pos - goal).norm(dim=-1) < goal_radius).to(pos.dtype).mean(-1),
    }
    lam = data.get(("agents", "lambda"), None)
    if lam is not None:
        out["lambda"] = lam.mean((-2, -1))
    return out
