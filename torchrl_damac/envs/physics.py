"""Batched MPE physics for disc agents among axis-aligned walls, as pure tensor functions.

State is kept as separate x and y *planes*, each ``[n, *B]``: agents first, environments last
(structure of arrays). Every pairwise term ``[n, n, *B]`` or ``[W, n, *B]`` then runs over one long
contiguous innermost dimension, which is what makes the step fast on a CPU: the kernels vectorise
along the thousands of environments, not along a handful of agents (``[B, n, n]``) or a trailing
x/y pair (``[B, n, W, 2]``). ``python -m benchmarks.env_throughput`` measures the step
(benchmarks/RESULTS.md, section "Environment throughput").
No function loops over environments, agents or pairs. Constants and formulas are MPE's (``mpe2``
1.1.1, ``_mpe_utils/core.py``):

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


def _penetration(gap: torch.Tensor, k: float) -> torch.Tensor:
    """``k * softplus(-gap / k)``: MPE's penetration depth for a signed gap ``d - d_min``."""
    # threshold 40, not torch's default 20: above 20 torch returns x itself and drops log1p(e^-x) ~ 2e-9,
    # a deviation from MPE's logaddexp that contacts amplify; above 40 it is below float64 resolution
    return F.softplus((-gap / k).clamp_min(_SOFTPLUS_FLOOR), threshold=40.0) * k


def agent_contact_forces(
    x: torch.Tensor, y: torch.Tensor, radius: float, contact_force: float, k: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """Sum of MPE contact forces on every agent from every other agent.

    Args:
        x, y: ``[n, *B]`` agent centres.
        radius: agent radius (all agents equal), so ``d_min = 2 * radius``.

    Returns:
        ``(fx, fy)``, each ``[n, *B]``:
        ``sum_{j != i} contact_force * (p_i - p_j) / d_ij * k softplus(-(d_ij - 2 r) / k)``.
    """
    dx = x.unsqueeze(1) - x.unsqueeze(0)  # [n, n, *B], dx[i, j] = x_i - x_j
    dy = y.unsqueeze(1) - y.unsqueeze(0)
    n = x.shape[0]
    not_self = ~torch.eye(n, dtype=torch.bool, device=x.device).reshape(n, n, *([1] * (x.dim() - 1)))
    dist = torch.where(not_self, (dx * dx + dy * dy).sqrt(), 1.0).clamp_min(1e-12)
    magnitude = torch.where(not_self, contact_force * _penetration(dist - 2 * radius, k) / dist, 0.0)
    return (dx * magnitude).sum(1), (dy * magnitude).sum(1)


def _box_planes(boxes: torch.Tensor, ndim: int):
    """Split ``[W, 4]`` boxes into four ``[W, 1, ..., 1]`` planes broadcasting against ``[n, *B]``."""
    planes = boxes.reshape(boxes.shape[0], *([1] * ndim), 4)
    return planes[..., 0], planes[..., 1], planes[..., 2], planes[..., 3]


def wall_contact_forces(
    x: torch.Tensor, y: torch.Tensor, boxes: torch.Tensor, radius: float, contact_force: float, k: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """MPE-style soft contact force of every wall box on every agent.

    The distance is from the agent's centre to the closest point of the box, ``d_min = radius``.

    Args:
        x, y: ``[n, *B]`` agent centres.
        boxes: ``[W, 4]`` ``(x_min, y_min, x_max, y_max)``.

    Returns:
        ``(fx, fy)``, each ``[n, *B]``, summed over walls.
    """
    if boxes.shape[0] == 0:
        return torch.zeros_like(x), torch.zeros_like(y)
    lo_x, lo_y, hi_x, hi_y = _box_planes(boxes, x.dim())
    dx = x - torch.maximum(torch.minimum(x, hi_x), lo_x)  # [W, n, *B]: x minus the box's closest x
    dy = y - torch.maximum(torch.minimum(y, hi_y), lo_y)
    dist = (dx * dx + dy * dy).sqrt().clamp_min(1e-12)
    magnitude = contact_force * _penetration(dist - radius, k) / dist
    return (dx * magnitude).sum(0), (dy * magnitude).sum(0)


def integrate(x, y, vx, vy, fx, fy, c: MPEConstants):
    """One explicit Euler step with damping and optional speed cap, in the order ``c.integrator`` names.

    ``velocity_first``: ``v = (1 - damping) v + F/m dt; clamp; p += v dt``.
    ``position_first`` (mpe2): ``p += v dt; v = (1 - damping) v + F/m dt; clamp``.

    Returns ``(x, y, vx, vy)``, each of the input shape (``[n, *B]``).
    """
    new_vx = vx * (1 - c.damping) + fx * (c.dt / c.mass)
    new_vy = vy * (1 - c.damping) + fy * (c.dt / c.mass)
    if c.max_speed is not None:
        speed = (new_vx * new_vx + new_vy * new_vy).sqrt()
        scale = torch.where(speed > c.max_speed, c.max_speed / speed.clamp_min(1e-12), 1.0)
        new_vx, new_vy = new_vx * scale, new_vy * scale
    if c.integrator == "velocity_first":
        return x + new_vx * c.dt, y + new_vy * c.dt, new_vx, new_vy
    return x + vx * c.dt, y + vy * c.dt, new_vx, new_vy


def _sweep(a0, a1, b, lo_a, hi_a, lo_b, hi_b, lo_bound, hi_bound):
    """Move along one axis from ``a0`` to ``a1`` at cross coordinate ``b``; stop at the first face.

    Boxes whose open extent along the other axis contains ``b`` block the move. Returns the clamped
    coordinate and whether the move was stopped, each ``[n, *B]``.
    """
    eps = 1e-9
    if lo_a.shape[0] == 0:  # no walls: only the bounds stop the move (amin over zero walls would fail)
        clamped = a1.clamp(lo_bound, hi_bound)
        return clamped, clamped != a1
    across = (b > lo_b) & (b < hi_b)  # [W, n, *B]
    ahead = torch.where(across & (lo_a >= a0 - eps) & (lo_a < a1), lo_a, float("inf")).amin(0)
    behind = torch.where(across & (hi_a <= a0 + eps) & (hi_a > a1), hi_a, float("-inf")).amax(0)
    clamped = torch.minimum(torch.maximum(a1, behind), ahead).clamp(lo_bound, hi_bound)
    return clamped, clamped != a1


def clamp_to_free_space(x0, y0, x1, y1, vx, vy, inflated: torch.Tensor, free_bounds):
    """Swept, axis-separated clamp of a move against solid boxes and the world bounds.

    The move from ``(x0, y0)`` (outside every box) to ``(x1, y1)`` is applied along x first and then
    along y; along each axis the centre stops at the first face it would cross, and the velocity
    component along that axis is zeroed. A centre that starts outside every box therefore ends
    outside every box (touching allowed), whatever the step length: no tunnelling.

    Args:
        x0, y0, x1, y1, vx, vy: ``[n, *B]``.
        inflated: ``[W, 4]`` wall boxes already inflated by the agent radius.
        free_bounds: ``(x_min, y_min, x_max, y_max)`` the centres must stay in (bounds shrunk by the radius).

    Returns:
        ``(x, y, vx, vy)`` after the clamp, each ``[n, *B]``.
    """
    lo_x, lo_y, hi_x, hi_y = _box_planes(inflated, x0.dim())
    bx0, by0, bx1, by1 = free_bounds
    x, hit_x = _sweep(x0, x1, y0, lo_x, hi_x, lo_y, hi_y, bx0, bx1)
    y, hit_y = _sweep(y0, y1, x, lo_y, hi_y, lo_x, hi_x, by0, by1)
    return x, y, torch.where(hit_x, 0.0, vx), torch.where(hit_y, 0.0, vy)


def inside_boxes(pos: torch.Tensor, boxes: torch.Tensor) -> torch.Tensor:
    """Whether each centre ``[*B, n, 2]`` lies strictly inside any box ``[W, 4]``: bool ``[*B, n]``."""
    p = pos.unsqueeze(-2)
    inside = (p > boxes[:, :2]).all(-1) & (p < boxes[:, 2:]).all(-1)
    return inside.any(-1)
