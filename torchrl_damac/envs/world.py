"""The navigation world: one batched step of physics, observations and rewards, without TorchRL.

:class:`NavigationWorld` holds a scenario's constant tensors (walls, sensor table, spawn areas) and
offers pure methods over state *planes* ``x, y, vx, vy, gx, gy``, each ``[n, B]`` (agents first; see
:mod:`torchrl_damac.envs.physics` for why), returning observations and rewards in the env's
``[B, n, ...]`` layout. The TorchRL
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

from ..scenario import Scenario
from .physics import (
    ACTION_DIRECTIONS,
    MPEConstants,
    agent_contact_forces,
    clamp_to_free_space,
    integrate,
    wall_contact_forces,
)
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
        directions = torch.tensor(ACTION_DIRECTIONS, **fkw)
        self.direction_x, self.direction_y = directions[:, 0].contiguous(), directions[:, 1].contiguous()
        self.walls = scenario.walls.to(**fkw)
        r = self.radius
        self.inflated = (self.walls + torch.tensor([-r, -r, r, r], **fkw)).contiguous()
        b = scenario.bounds
        self.free_bounds = (b[0] + r, b[1] + r, b[2] - r, b[3] - r)
        self.range_table = RangeTable(b, scenario.solid_boxes, self.n_rays, self.sensor_range,
                                      sensor_resolution)
        self.range_table.to(self.device, dtype)
        # flat indices i * n + j of the pairs j != i, agent-major: [n (n - 1)]
        pairs = torch.arange(n * n).reshape(n, n)
        self.not_self = ~torch.eye(n, dtype=torch.bool)
        self.others_flat = pairs[self.not_self].to(self.device)
        self.not_self_planes = self.not_self.unsqueeze(-1).to(self.device)  # [n, n, 1]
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
                    # centres keep the disc inside
                    boxes[k, s] = torch.tensor((x0 + r, y0 + r, x1 - r, y1 - r))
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

    def sample_episode(
        self, batch: int, generator: torch.Generator, *, separate: bool = True, max_rounds: int = 1000
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Draw starts and goals for ``batch`` environments: ``(start, goal)``, each ``[batch, n, 2]``.

        Each agent draws a route uniformly, then a box of the route's area with probability
        proportional to its area, then a point uniformly in that box shrunk by the agent radius.
        With ``separate`` (the default), starts closer than ``2 r`` to a lower-indexed agent's start are
        redrawn (same route, all environments at once) until no two discs overlap, so no episode
        begins with a collision penalty and a contact impulse the policy did not cause; more than
        ``max_rounds`` rounds raise (the spawn areas are too crowded for ``n`` discs).
        """
        n_routes = len(self.scenario.routes)
        route = torch.randint(n_routes, (batch, self.n_agents), generator=generator, device=self.device)
        start = self._sample_in("spawn", route, generator)
        if separate and self.n_agents > 1:
            lower = torch.ones(self.n_agents, self.n_agents, dtype=torch.bool, device=self.device).tril(-1)
            for _ in range(max_rounds):
                close = torch.cdist(start, start) < 2 * self.radius  # [B, n, n]
                redraw = (close & lower).any(-1)  # agent i overlaps some j < i: [B, n]
                if not bool(redraw.any()):
                    break
                start = torch.where(redraw.unsqueeze(-1), self._sample_in("spawn", route, generator), start)
            else:
                raise RuntimeError(
                    f"scenario {self.scenario.name!r}: {max_rounds} rounds of redrawing left overlapping "
                    f"starts; the spawn areas are too small for {self.n_agents} discs of radius "
                    f"{self.radius} (use separate_spawns=False or larger areas)"
                )
        return start, self._sample_in("goal", route, generator)

    # -------------------------------------------------------------------- step
    def forces(self, x, y, action):
        """Total force ``(fx, fy)`` on every agent, planes ``[n, B]``: action, agent and wall contacts.

        ``action`` is int64 ``[n, B]``.
        """
        c = self.constants
        fx = self.direction_x[action] * c.sensitivity
        fy = self.direction_y[action] * c.sensitivity
        ax, ay = agent_contact_forces(x, y, self.radius, c.contact_force, c.contact_margin)
        wx, wy = wall_contact_forces(x, y, self.walls, self.radius, c.contact_force, c.contact_margin)
        return fx + ax + wx, fy + ay + wy

    def physics(self, x, y, vx, vy, action):
        """One MPE step with solid walls on planes ``[n, B]``: ``(x, y, vx, vy) -> (x', y', vx', vy')``."""
        fx, fy = self.forces(x, y, action)
        x1, y1, vx, vy = integrate(x, y, vx, vy, fx, fy, self.constants)
        return clamp_to_free_space(x, y, x1, y1, vx, vy, self.inflated, self.free_bounds)

    def observe(self, x, y, vx, vy, gx, gy) -> torch.Tensor:
        """Observations ``[B, n, obs_dim]`` (layout in the module docstring) from planes ``[n, B]``."""
        n = self.n_agents
        own = torch.stack((vx, vy, x, y, gx - x, gy - y), -1)  # [n, B, 6]
        # rel[i, j] = p_j - p_i for the pairs j != i: [n (n - 1), B]
        rel_x = (x.unsqueeze(0) - x.unsqueeze(1)).flatten(0, 1)[self.others_flat]
        rel_y = (y.unsqueeze(0) - y.unsqueeze(1)).flatten(0, 1)[self.others_flat]
        # [n, B, n-1, 2]
        others = torch.stack((rel_x, rel_y), -1).reshape(n, n - 1, x.shape[-1], 2).permute(0, 2, 1, 3)
        parts = [own, others.flatten(-2)]
        if self.n_rays:
            parts.append(self.range_table.lookup(x, y) * (1.0 / self.sensor_range))  # [n, B, K]
        return torch.cat(parts, -1).transpose(0, 1).contiguous()

    def events(self, x, y, gx, gy):
        """Per-agent distance to goal, collision count and at-goal flag: planes ``[n, B]``."""
        dist = ((x - gx).square() + (y - gy).square()).sqrt()
        pair = (x.unsqueeze(1) - x.unsqueeze(0)).square() + (y.unsqueeze(1) - y.unsqueeze(0)).square()
        collisions = ((pair < (2 * self.radius) ** 2) & self.not_self_planes).sum(1)  # [n, B]
        return dist, collisions, dist < self.scenario.goal_radius

    def reward(self, x, y, gx, gy) -> torch.Tensor:
        """Per-agent reward ``[B, n]`` at the state given as planes ``[n, B]`` (formula in the module
        docstring)."""
        w = self.scenario.reward
        dist, collisions, at_goal = self.events(x, y, gx, gy)
        team = at_goal.sum(0, keepdim=True).to(x.dtype)  # [1, B]: agents at their goal, given to all
        return (team * w.at_goal - dist * w.distance - collisions.to(x.dtype) * w.collision).t()

    def step(self, x, y, vx, vy, gx, gy, action):
        """The raw step on planes ``[n, B]`` with actions ``[B, n]`` (the env's layout).

        Returns ``(x', y', vx', vy', obs', reward')``: planes ``[n, B]``, obs ``[B, n, obs_dim]`` and
        reward ``[B, n]``.
        """
        x, y, vx, vy = self.physics(x, y, vx, vy, action.t())
        return x, y, vx, vy, self.observe(x, y, vx, vy, gx, gy), self.reward(x, y, gx, gy)
