"""The navigation world: one batched step of physics, observations and rewards, without TorchRL.

:class:`NavigationWorld` holds a scenario's constant tensors (walls, sensor table, spawn areas) and
offers pure methods over state tensors ``pos, vel, goal`` of shape ``[B, n, 2]``. The TorchRL
environment (:mod:`torchrl_damac.envs.navigation`) and the PettingZoo view both call it, and
benchmarks time :meth:`NavigationWorld.step` as the raw step.

Observation of agent ``i`` (``obs_dim = 6 + 2 (n - 1) + n_rays``), in this order:

====================  ======================  ==============================================
slice                 content                 units
====================  ======================  ==============================================
``[0:2]``             own velocity            world units per second
``[2:4]``             own position            world coordinates
``[4:6]``             goal minus position     world units
``[6:6+2(n-1)]``      others minus position   agents ``j != i`` in index order
``[6+2(n-1):]``       wall ranges             ``n_rays`` readings / ``sensor_range`` in [0, 1]
====================  ======================  ==============================================

Reward of agent ``i`` at the state after the physics step (as MPE computes it):
``r_i = -w_d ||p_i - g_i|| - w_c #{j != i: ||p_i - p_j|| < 2 r} + w_g #{j: ||p_j - g_j|| < goal_radius}``.
"""
from __future__ import annotations

import torch

from .physics import (
    ACTION_DIRECTIONS,
    MPEConstants,
    action_force,
    agent_contact_forces,
    clamp_to_free_space,
    integrate,
    wall_contact_forces,
)
from .scenario import Scenario
from .sensors import RangeTable

__all__ = ["NavigationWorld", "N_ACTIONS"]

N_ACTIONS = len(ACTION_DIRECTIONS)


class NavigationWorld:
    """Batched physics, sensing and reward of a :class:`Scenario`.

    Args:
        scenario: the layout and rules.
        constants: MPE constants (integrator order included).
        n_rays: wall-range sensors per agent (0 disables them).
        sensor_range: cap of a range reading, world units.
        sensor_resolution: raster side of the precomputed range table.
        device, dtype: where and in which precision state lives.
    """

    def __init__(
        self,
        scenario: Scenario,
        constants: MPEConstants = MPEConstants(),
        *,
        n_rays: int = 8,
        sensor_range: float = 1.0,
        sensor_resolution: float = 0.02,
        device="cpu",
        dtype=torch.float32,
    ):
        if not sensor_range > 0:
            raise ValueError(f"sensor_range must be > 0, got {sensor_range!r}")
        self.scenario = scenario
        self.constants = constants
        self.device = torch.device(device)
        self.dtype = dtype
        self.n_agents = n = scenario.n_agents
        self.radius = float(scenario.agent_radius)
        self.n_rays = int(n_rays)
        self.sensor_range = float(sensor_range)
        self.obs_dim = 6 + 2 * (n - 1) + self.n_rays
        fkw = dict(device=self.device, dtype=dtype)
        self.directions = torch.tensor(ACTION_DIRECTIONS, **fkw)
        self.walls = scenario.walls.to(**fkw)
        solid = scenario.solid_boxes
        r = self.radius
        self.inflated = (solid + torch.tensor([-r, -r, r, r])).to(**fkw)
        self.range_table = RangeTable(scenario.bounds, solid, self.n_rays, self.sensor_range, sensor_resolution)
        self.range_table.to(self.device, dtype)
        # others[i] lists the agents j != i in index order: [n, n - 1]
        idx = torch.arange(n)
        self.others = torch.stack([torch.cat((idx[:i], idx[i + 1:])) for i in range(n)]).to(self.device)
        self.not_self = ~torch.eye(n, dtype=torch.bool, device=self.device)
        self._build_areas(fkw)

    # ---------------------------------------------------------------- spawning
    def _build_areas(self, fkw) -> None:
        """Pad every route's spawn and goal boxes into ``[R, S, 4]`` tables with area weights ``[R, S]``."""
        r = self.radius
        for kind in ("spawn", "goal"):
            areas = [getattr(route, kind) for route in self.scenario.routes]
            s_max = max(len(a) for a in areas)
            boxes = torch.zeros(len(areas), s_max, 4, dtype=torch.float64)
            weights = torch.zeros(len(areas), s_max, dtype=torch.float64)
            for k, area in enumerate(areas):
                for s, (x0, y0, x1, y1) in enumerate(area):
                    boxes[k, s] = torch.tensor((x0 + r, y0 + r, x1 - r, y1 - r))  # centres keep the disc inside
                    weights[k, s] = (x1 - x0) * (y1 - y0)
            setattr(self, f"_{kind}_boxes", boxes.to(**fkw))
            setattr(self, f"_{kind}_weights", (weights / weights.sum(-1, keepdim=True)).to(**fkw))

    def _sample_in(self, kind: str, route: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
        boxes, weights = getattr(self, f"_{kind}_boxes"), getattr(self, f"_{kind}_weights")
        flat_route = route.reshape(-1)
        pick = torch.multinomial(weights[flat_route], 1, generator=generator).squeeze(-1)
        box = boxes[flat_route, pick]  # [B * n, 4]
        u = torch.rand(box.shape[0], 2, generator=generator, device=self.device, dtype=self.dtype)
        point = box[:, :2] + u * (box[:, 2:] - box[:, :2])
        return point.reshape(*route.shape, 2)

    def sample_episode(self, batch: int, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
        """Draw starts and goals for ``batch`` environments: ``(pos, goal)``, each ``[batch, n, 2]``.

        Each agent draws a route uniformly, then a box of the route's area with probability
        proportional to its area, then a point uniformly in that box shrunk by the agent radius.
        """
        n_routes = len(self.scenario.routes)
        route = torch.randint(n_routes, (batch, self.n_agents), generator=generator, device=self.device)
        return self._sample_in("spawn", route, generator), self._sample_in("goal", route, generator)

    # -------------------------------------------------------------------- step
    def forces(self, pos: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Total force on every agent ``[B, n, 2]``: action, agent contacts, wall contacts."""
        c = self.constants
        force = action_force(action, self.directions, c.sensitivity)
        force = force + agent_contact_forces(pos, self.radius, c.contact_force, c.contact_margin)
        return force + wall_contact_forces(pos, self.walls, self.radius, c.contact_force, c.contact_margin)

    def physics(self, pos: torch.Tensor, vel: torch.Tensor, action: torch.Tensor):
        """One MPE step with solid walls: ``(pos, vel) -> (pos', vel')``, each ``[B, n, 2]``."""
        new_pos, new_vel = integrate(pos, vel, self.forces(pos, action), self.constants)
        return clamp_to_free_space(pos, new_pos, new_vel, self.inflated)

    def observe(self, pos: torch.Tensor, vel: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """Observations ``[B, n, obs_dim]`` (layout in the module docstring)."""
        rel = pos.unsqueeze(-3) - pos.unsqueeze(-2)  # [B, n, n, 2], rel[b, i, j] = p_j - p_i
        others = rel.gather(-2, self.others.expand(*pos.shape[:-2], -1, -1).unsqueeze(-1).expand(
            *pos.shape[:-2], self.n_agents, self.n_agents - 1, 2))
        parts = [vel, pos, goal - pos, others.flatten(-2)]
        if self.n_rays:
            parts.append(self.range_table.lookup(pos) / self.sensor_range)
        return torch.cat(parts, -1)

    def events(self, pos: torch.Tensor, goal: torch.Tensor):
        """Per-agent distance to goal, collision count and at-goal flag, each ``[B, n]``."""
        dist = (pos - goal).square().sum(-1).sqrt()
        pair = (pos.unsqueeze(-2) - pos.unsqueeze(-3)).square().sum(-1)  # [B, n, n] squared
        collisions = ((pair < (2 * self.radius) ** 2) & self.not_self).sum(-1)
        return dist, collisions, dist < self.scenario.goal_radius

    def reward(self, pos: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """Per-agent reward ``[B, n]`` at the state ``pos`` (formula in the module docstring)."""
        w = self.scenario.reward
        dist, collisions, at_goal = self.events(pos, goal)
        team = at_goal.sum(-1, keepdim=True).to(pos.dtype)
        return -w.distance * dist - w.collision * collisions.to(pos.dtype) + w.at_goal * team

    def step(self, pos: torch.Tensor, vel: torch.Tensor, goal: torch.Tensor, action: torch.Tensor):
        """The raw step: ``(pos', vel', obs', reward')`` with obs ``[B, n, obs_dim]`` and reward ``[B, n]``."""
        pos, vel = self.physics(pos, vel, action)
        return pos, vel, self.observe(pos, vel, goal), self.reward(pos, goal)
