"""Batched MPE physics for disc agents among axis-aligned walls, as pure tensor functions.

Every function takes tensors with leading batch dimensions ``[*B, n_agents, ...]`` and loops over
neither environments, agents nor pairs. Constants and formulas are MPE's (``mpe2`` 1.1.1,
``_mpe_utils/core.py``):

* five discrete actions ``[no-op, -x, +x, -y, +y]`` give a force ``direction * sensitivity``
  (``sensitivity = 5.0``);
* the contact force between two discs at distance ``d`` (no cut-off) is
  ``F = contact_force * delta / d * k * softplus(-(d - d_min) / k)``, ``k = contact_margin``;
* damping ``v *= 1 - damping`` and explicit Euler with ``dt = 0.1``.

Walls act on agents with the same softplus force on the distance from the agent's centre to the
box (as the wall entities of MAAC's MPE fork do), and are in addition **solid**: after the
integration an axis-separated swept clamp stops every centre at the wall inflated by the agent
radius and zeroes the velocity component into it. At MPE constants a held action sinks a disc one
radius into a soft wall, and thin walls are crossed outright; the clamp makes that impossible at
any speed.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

__all__ = [
    "MPEConstants",
    "ACTION_DIRECTIONS",
    "action_force",
    "agent_contact_forces",
    "wall_contact_forces",
    "integrate",
    "clamp_to_free_space",
    "inside_boxes",
]

#: MPE's discrete action table, index -> unit direction: no-op, -x, +x, -y, +y.
ACTION_DIRECTIONS = ((0.0, 0.0), (-1.0, 0.0), (1.0, 0.0), (0.0, -1.0), (0.0, 1.0))

#: Arguments of softplus below this are treated as this (their contribution, < e^-40 * k, is far
#: below float64 resolution of any force); avoids slow denormal ``exp`` for far-apart pairs.
_SOFTPLUS_FLOOR = -40.0


@dataclass(frozen=True)
class MPEConstants:
    """MPE's world and entity constants (mpe2 ``World``/``Entity`` defaults)."""

    dt: float = 0.1
    damping: float = 0.25
    contact_force: float = 1e2
    contact_margin: float = 1e-3
    mass: float = 1.0
    sensitivity: float = 5.0
    max_speed: float | None = None
    #: ``"position_first"`` (mpe2, PettingZoo MPE v3, JaxMARL) or ``"velocity_first"`` (original
    #: OpenAI MPE, MAAC's fork, VMAS).
    integrator: str = "velocity_first"

    def __post_init__(self):
        allowed = ("velocity_first", "position_first")
        if self.integrator not in allowed:
            raise ValueError(f"unknown integrator {self.integrator!r}; allowed are {allowed}")
        for name in ("dt", "contact_force", "contact_margin", "mass", "sensitivity"):
            if not getattr(self, name) > 0:
                raise ValueError(f"MPEConstants.{name} must be > 0, got {getattr(self, name)!r}")
        if not 0 <= self.damping < 1:
            raise ValueError(f"MPEConstants.damping must be in [0, 1), got {self.damping!r}")
        if self.max_speed is not None and not self.max_speed > 0:
            raise ValueError(f"MPEConstants.max_speed must be > 0 or None, got {self.max_speed!r}")


def action_force(action: torch.Tensor, directions: torch.Tensor, sensitivity: float) -> torch.Tensor:
    """Force of discrete actions.

    Args:
        action: int64 ``[*B, n]`` in ``[0, 5)``.
        directions: ``[5, 2]`` table (:data:`ACTION_DIRECTIONS` as a tensor).
        sensitivity: MPE's ``accel`` default, 5.0.

    Returns:
        ``[*B, n, 2]`` force.
    """
    return directions[action] * sensitivity


def _softplus_contact(gap: torch.Tensor, k: float) -> torch.Tensor:
    """``k * softplus(-gap / k)``: MPE's penetration depth for a signed gap ``d - d_min``."""
    return F.softplus((-gap / k).clamp_min(_SOFTPLUS_FLOOR)) * k


def agent_contact_forces(pos: torch.Tensor, radius: float, contact_force: float, k: float) -> torch.Tensor:
    """Sum of MPE contact forces on every agent from every other agent.

    Args:
        pos: ``[*B, n, 2]`` agent centres.
        radius: agent radius (all agents equal), so ``d_min = 2 * radius``.

    Returns:
        ``[*B, n, 2]``: ``sum_j contact_force * (p_i - p_j) / d_ij * k softplus(-(d_ij - d_min) / k)``.
    """
    delta = pos.unsqueeze(-2) - pos.unsqueeze(-3)  # [*B, n, n, 2], delta[i, j] = p_i - p_j
    dist = delta.square().sum(-1).sqrt()  # [*B, n, n]
    n = pos.shape[-2]
    not_self = ~torch.eye(n, dtype=torch.bool, device=pos.device)
    safe = torch.where(not_self, dist, torch.ones_like(dist)).clamp_min(1e-12)
    magnitude = contact_force * _softplus_contact(safe - 2 * radius, k) / safe
    magnitude = torch.where(not_self, magnitude, torch.zeros_like(magnitude))
    return (delta * magnitude.unsqueeze(-1)).sum(-2)


def _box_offset(pos: torch.Tensor, boxes: torch.Tensor) -> torch.Tensor:
    """``p - closest point of each box``: ``[*B, n, W, 2]`` for ``pos [*B, n, 2]``, ``boxes [W, 4]``."""
    p = pos.unsqueeze(-2)
    closest = torch.maximum(torch.minimum(p, boxes[:, 2:]), boxes[:, :2])
    return p - closest


def wall_contact_forces(
    pos: torch.Tensor, boxes: torch.Tensor, radius: float, contact_force: float, k: float
) -> torch.Tensor:
    """MPE-style soft contact force of every wall box on every agent.

    The distance is from the agent's centre to the closest point of the box, ``d_min = radius``.

    Args:
        pos: ``[*B, n, 2]``.
        boxes: ``[W, 4]`` ``(x_min, y_min, x_max, y_max)``.

    Returns:
        ``[*B, n, 2]`` summed over walls.
    """
    if boxes.shape[0] == 0:
        return torch.zeros_like(pos)
    delta = _box_offset(pos, boxes)  # [*B, n, W, 2]
    dist = delta.square().sum(-1).sqrt().clamp_min(1e-12)
    magnitude = contact_force * _softplus_contact(dist - radius, k) / dist
    return (delta * magnitude.unsqueeze(-1)).sum(-2)


def integrate(
    pos: torch.Tensor, vel: torch.Tensor, force: torch.Tensor, c: MPEConstants
) -> tuple[torch.Tensor, torch.Tensor]:
    """One explicit Euler step with damping and optional speed cap, in the order ``c.integrator`` names.

    ``velocity_first``: ``v = (1 - damping) v + F/m dt; clamp; p += v dt``.
    ``position_first`` (mpe2): ``p += v dt; v = (1 - damping) v + F/m dt; clamp``.
    """
    new_vel = vel * (1 - c.damping) + force * (c.dt / c.mass)
    if c.max_speed is not None:
        speed = new_vel.square().sum(-1, keepdim=True).sqrt()
        new_vel = torch.where(speed > c.max_speed, new_vel / speed.clamp_min(1e-12) * c.max_speed, new_vel)
    if c.integrator == "velocity_first":
        return pos + new_vel * c.dt, new_vel
    return pos + vel * c.dt, new_vel


def clamp_to_free_space(
    old_pos: torch.Tensor, new_pos: torch.Tensor, vel: torch.Tensor, inflated: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Swept, axis-separated clamp of a move against solid boxes.

    The move from ``old_pos`` (outside every box) to ``new_pos`` is applied along x first and then
    along y; along each axis the centre stops at the first face it would cross, and the velocity
    component along that axis is zeroed. A centre that starts outside every box therefore ends
    outside every box (touching allowed), whatever the step length: no tunnelling.

    Args:
        old_pos, new_pos, vel: ``[*B, n, 2]``.
        inflated: ``[W, 4]`` boxes already inflated by the agent radius.

    Returns:
        ``(pos, vel)`` after the clamp, each ``[*B, n, 2]``.
    """
    lo_x, lo_y, hi_x, hi_y = inflated.unbind(-1)  # each [W]
    x0, y0 = old_pos[..., 0], old_pos[..., 1]
    x1, y1 = new_pos[..., 0], new_pos[..., 1]
    vx, vy = vel[..., 0], vel[..., 1]
    eps = 1e-9

    def sweep(a0, a1, b, lo_a, hi_a, lo_b, hi_b):
        # boxes whose open extent along the other axis contains b block motion along this axis
        a0_, a1_, b_ = a0.unsqueeze(-1), a1.unsqueeze(-1), b.unsqueeze(-1)  # [*B, n, 1]
        across = (b_ > lo_b) & (b_ < hi_b)
        inf = torch.full_like(a1_, float("inf"))
        ahead = torch.where(across & (lo_a >= a0_ - eps) & (lo_a < a1_), lo_a, inf).amin(-1)
        behind = torch.where(across & (hi_a <= a0_ + eps) & (hi_a > a1_), hi_a, -inf).amax(-1)
        clamped = torch.minimum(torch.maximum(a1, behind), ahead)
        return clamped, clamped != a1

    x, hit_x = sweep(x0, x1, y0, lo_x, hi_x, lo_y, hi_y)
    y, hit_y = sweep(y0, y1, x, lo_y, hi_y, lo_x, hi_x)
    vx = torch.where(hit_x, torch.zeros_like(vx), vx)
    vy = torch.where(hit_y, torch.zeros_like(vy), vy)
    return torch.stack((x, y), -1), torch.stack((vx, vy), -1)


def inside_boxes(pos: torch.Tensor, boxes: torch.Tensor) -> torch.Tensor:
    """Whether each centre lies strictly inside any box: bool ``[*B, n]``."""
    p = pos.unsqueeze(-2)
    inside = (p > boxes[:, :2]).all(-1) & (p < boxes[:, 2:]).all(-1)
    return inside.any(-1)
