"""A VMAS scenario with the geometry of one of our :class:`~torchrl_damac.envs.Scenario` layouts.

The throughput peer of :mod:`benchmarks.env_throughput`: the same walls, agent count, agent radius,
spawn and goal areas as ours, written against VMAS's public scenario API (``BaseScenario`` with
``make_world`` / ``reset_world_at`` / ``observation`` / ``reward``), so that both simulators step the
same world:

* every wall box ``(x0, y0, x1, y1)`` of ``scenario.wall_boxes`` is a collidable, non-movable
  ``Landmark`` with ``Box(length=x1 - x0, width=y1 - y0)`` centred on the box (the ASCII maps'
  border cells are walls too, so no ``x_semidim``/``y_semidim`` is needed);
* ``scenario.n_agents`` non-rotating ``Sphere(radius=scenario.agent_radius)`` agents with MPE's
  constants (mass 1, force ``5 * u`` through ``u_multiplier``, ``dt = 0.1``, drag 0.25, contact
  force 100, contact margin 1e-3);
* at reset each agent draws a route uniformly, then a point uniformly (by area) in the route's spawn
  boxes shrunk by the radius for its start, and likewise in the goal boxes for its goal;
* observation of agent i: own position, own velocity, goal minus position, every other agent's
  position minus own (``6 + 2 (n - 1)`` floats, as ours without the wall ranges);
  reward ``-w_d ||p_i - g_i||``.

With ``continuous_actions=False`` VMAS gives each agent 9 flat actions (3 per axis: stay, -, +);
:data:`MPE_ACTIONS_AS_VMAS` lists the five of them that are MPE's no-op, -x, +x, -y, +y.

VMAS is an optional benchmark dependency: importing this module raises ``ImportError`` without it.
"""
from __future__ import annotations

import torch
from vmas.simulator.core import Agent, Box, Landmark, Sphere, World
from vmas.simulator.scenario import BaseScenario

from torchrl_damac.envs import Scenario

__all__ = ["LayoutScenario", "MPE_ACTIONS_AS_VMAS"]

#: VMAS flat discrete index ``3 * i_x + i_y`` (per axis 0 stay, 1 decrement, 2 increment) of MPE's
#: actions no-op, -x, +x, -y, +y.
MPE_ACTIONS_AS_VMAS = (0, 3, 6, 1, 2)


def _area_table(areas, radius: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Pad the routes' areas into boxes of admissible centres ``[R, S, 4]`` and area weights ``[R, S]``."""
    s_max = max(len(area) for area in areas)
    boxes = torch.zeros(len(areas), s_max, 4)
    weights = torch.zeros(len(areas), s_max)
    for k, area in enumerate(areas):
        for s, (x0, y0, x1, y1) in enumerate(area):
            boxes[k, s] = torch.tensor((x0 + radius, y0 + radius, x1 - radius, y1 - radius))
            weights[k, s] = (x1 - x0) * (y1 - y0)
    return boxes, weights


class LayoutScenario(BaseScenario):
    """VMAS scenario of a ``layout`` :class:`Scenario`, passed as ``vmas.make_env(..., layout=...)``."""

    def make_world(self, batch_dim: int, device: torch.device, **kwargs) -> World:
        layout = kwargs.pop("layout", None)
        if not isinstance(layout, Scenario):
            raise TypeError(f"LayoutScenario needs layout=<a torchrl_damac Scenario>, "
                            f"got {type(layout).__name__}")
        if kwargs:
            raise ValueError(f"unknown LayoutScenario option(s) {sorted(kwargs)}; allowed is 'layout'")
        self.layout = layout
        self.n_agents = n = layout.n_agents
        self.distance_weight = layout.reward.distance
        r = layout.agent_radius
        world = World(batch_dim, device, dt=0.1, drag=0.25, collision_force=100.0, contact_margin=1e-3)
        for i in range(n):
            agent = Agent(name=f"agent_{i}", shape=Sphere(radius=r), rotatable=False, u_multiplier=5.0)
            world.add_agent(agent)
        self.walls = []
        for w, (x0, y0, x1, y1) in enumerate(layout.wall_boxes):
            box = Box(length=x1 - x0, width=y1 - y0)  # length along x, width along y
            wall = Landmark(name=f"wall_{w}", shape=box, collide=True, movable=False)
            world.add_landmark(wall)
            self.walls.append((wall, torch.tensor(((x0 + x1) / 2, (y0 + y1) / 2), device=device)))
        # boxes of admissible centres [R, S, 4] and their area weights [R, S], per route R
        spawn = _area_table([route.spawn for route in layout.routes], r)
        goal = _area_table([route.goal for route in layout.routes], r)
        self.spawn_boxes, self.spawn_weights = (t.to(device) for t in spawn)
        self.goal_boxes, self.goal_weights = (t.to(device) for t in goal)
        self.goal = torch.zeros(batch_dim, n, 2, device=device)  # [B, n, 2]
        self.agent_index = {agent.name: i for i, agent in enumerate(world.agents)}
        return world

    def _sample(self, boxes: torch.Tensor, weights: torch.Tensor, route: torch.Tensor) -> torch.Tensor:
        """Uniform points ``[*route.shape, 2]`` in the (area-weighted) boxes of each drawn route."""
        flat = route.reshape(-1)
        pick = torch.multinomial(weights[flat], 1).squeeze(-1)
        box = boxes[flat, pick]  # [M, 4]
        u = torch.rand(flat.shape[0], 2, device=box.device)
        return (box[:, :2] + u * (box[:, 2:] - box[:, :2])).reshape(*route.shape, 2)

    def reset_world_at(self, env_index: int | None = None):
        batch = self.world.batch_dim if env_index is None else 1
        route = torch.randint(len(self.layout.routes), (batch, self.n_agents), device=self.world.device)
        start = self._sample(self.spawn_boxes, self.spawn_weights, route)  # [batch, n, 2]
        goal = self._sample(self.goal_boxes, self.goal_weights, route)
        for wall, centre in self.walls:
            wall.set_pos(centre if env_index is not None else centre.expand(batch, 2), batch_index=env_index)
        for i, agent in enumerate(self.world.agents):
            agent.set_pos(start[0, i] if env_index is not None else start[:, i], batch_index=env_index)
        if env_index is None:
            self.goal = goal
        else:
            self.goal[env_index] = goal[0]

    def observation(self, agent: Agent) -> torch.Tensor:
        """``[B, 6 + 2 (n - 1)]``: position, velocity, goal - position, the other agents' positions - own."""
        i = self.agent_index[agent.name]
        pos = agent.state.pos
        others = torch.stack([o.state.pos for o in self.world.agents if o is not agent], 1) - pos.unsqueeze(1)
        return torch.cat((pos, agent.state.vel, self.goal[:, i] - pos, others.flatten(1)), -1)

    def reward(self, agent: Agent) -> torch.Tensor:
        """``[B]``: ``-w_d ||p_i - g_i||``."""
        i = self.agent_index[agent.name]
        return -self.distance_weight * (agent.state.pos - self.goal[:, i]).norm(dim=-1)
