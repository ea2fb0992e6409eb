"""Independent reference implementations for the environment tests (numpy, loops are fine here).

* :func:`np_wall_force`: MPE's softplus contact force of axis-aligned boxes, from the closest point of
  each box, written per agent and per box.
* :func:`np_clamp`: the solid-wall rule as documented (a move applied along x, then along y; along each
  axis the centre stops at the first face of a radius-inflated box it would cross; that velocity
  component becomes zero).
* :func:`mpe_world`: an ``mpe2`` ``World`` of discs, optionally integrating in the original MPE order
  (velocity first) and optionally with the two wall rules above as a second code path.
* :func:`np_ray_ranges`: distance along a ray to the first box (slab method).
"""
from __future__ import annotations

import numpy as np
from mpe2._mpe_utils.core import Agent, World

#: MPE's discrete action directions: no-op, -x, +x, -y, +y (mpe2 ``simple_env`` discrete actions).
DIRS = np.array([[0.0, 0.0], [-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]])

#: faces within this distance behind a centre still block it (a centre resting on a face)
FACE_EPS = 1e-9


def np_wall_force(pos, boxes, radius, contact_force=1e2, k=1e-3):
    """``[n, 2]`` force of every box on every disc: ``cf * (p - c)/d * k * log(1 + exp(-(d - r)/k))``."""
    pos = np.asarray(pos, dtype=np.float64)
    out = np.zeros_like(pos)
    for i, p in enumerate(pos):
        for x0, y0, x1, y1 in np.asarray(boxes, dtype=np.float64):
            closest = np.array([min(max(p[0], x0), x1), min(max(p[1], y0), y1)])
            delta = p - closest
            dist = np.sqrt(np.sum(delta**2))
            if dist == 0.0:  # centre inside the box: no defined direction (never happens after a step)
                continue
            penetration = np.logaddexp(0.0, -(dist - radius) / k) * k
            out[i] += contact_force * delta / dist * penetration
    return out


def np_clamp(old, new, vel, inflated):
    """Apply the solid-wall rule to one disc: returns ``(pos, vel)`` as numpy arrays ``[2]``."""
    pos = np.array(old, dtype=np.float64)
    target = np.array(new, dtype=np.float64)
    vel = np.array(vel, dtype=np.float64)
    for axis in (0, 1):
        other = 1 - axis
        start, end = pos[axis], target[axis]
        stop = end
        for box in np.asarray(inflated, dtype=np.float64):
            lo, hi = box[axis], box[axis + 2]
            if not (box[other] < pos[other] < box[other + 2]):
                continue  # the box is beside the centre's line of motion
            if end > start and start - FACE_EPS <= lo < end:
                stop = min(stop, lo)
            if end < start and end < hi <= start + FACE_EPS:
                stop = max(stop, hi)
        if stop != end:
            vel[axis] = 0.0
        pos[axis] = stop
    return pos, vel


class _OracleWorld(World):
    """mpe2's World with an integrator order switch and optional solid walls (numpy, per agent)."""

    order = "position_first"
    walls = None  # [W, 4] boxes pushing with the soft contact force
    inflated = None  # [S, 4] solid boxes, already inflated by the radius

    def apply_environment_force(self, p_force):
        p_force = super().apply_environment_force(p_force)
        if self.walls is not None and len(self.walls):
            pos = np.stack([a.state.p_pos for a in self.agents])
            radius = self.agents[0].size
            wall = np_wall_force(pos, self.walls, radius, self.contact_force, self.contact_margin)
            for i in range(len(self.agents)):
                p_force[i] = p_force[i] + wall[i]
        return p_force

    def integrate_state(self, p_force):
        old = [a.state.p_pos.copy() for a in self.agents]
        if self.order == "position_first":
            super().integrate_state(p_force)
        else:  # the original OpenAI MPE order: damp, accelerate, cap, then move
            for i, entity in enumerate(self.entities):
                if not entity.movable:
                    continue
                entity.state.p_vel = entity.state.p_vel * (1 - self.damping)
                if p_force[i] is not None:
                    entity.state.p_vel = entity.state.p_vel + (p_force[i] / entity.mass) * self.dt
                if entity.max_speed is not None:
                    speed = np.sqrt(np.sum(entity.state.p_vel**2))
                    if speed > entity.max_speed:
                        entity.state.p_vel = entity.state.p_vel / speed * entity.max_speed
                entity.state.p_pos = entity.state.p_pos + entity.state.p_vel * self.dt
        if self.inflated is not None:
            for a, p0 in zip(self.agents, old):
                a.state.p_pos, a.state.p_vel = np_clamp(p0, a.state.p_pos, a.state.p_vel, self.inflated)


def mpe_world(n, radius, *, order="position_first", max_speed=None, walls=None, inflated=None):
    """An mpe2 World of ``n`` silent disc agents (no landmarks)."""
    world = _OracleWorld()
    world.order = order
    world.walls = None if walls is None else np.asarray(walls, dtype=np.float64)
    world.inflated = None if inflated is None else np.asarray(inflated, dtype=np.float64)
    for i in range(n):
        agent = Agent()
        agent.name = f"agent_{i}"
        agent.size = radius
        agent.silent = True
        agent.max_speed = max_speed
        world.agents.append(agent)
    return world


def mpe_run(world, pos, vel, actions, sensitivity=5.0):
    """Step ``world`` from ``pos, vel [n, 2]``.

    ``actions`` is an int array ``[T, n]`` or a policy ``(t, positions [n, 2]) -> [n]`` run for its
    ``steps`` attribute. Returns positions and velocities ``[T, n, 2]`` and the actions ``[T, n]``.
    """
    for a, p, v in zip(world.agents, pos, vel):
        a.state.p_pos = np.array(p, dtype=np.float64)
        a.state.p_vel = np.array(v, dtype=np.float64)
    steps = actions.steps if callable(actions) else len(actions)
    out_p, out_v, taken = [], [], []
    for t in range(steps):
        now = np.stack([a.state.p_pos for a in world.agents])
        act = actions(t, now) if callable(actions) else actions[t]
        for a, k in zip(world.agents, act):
            a.action.u = DIRS[k] * sensitivity
        world.step()
        taken.append(np.asarray(act))
        out_p.append(np.stack([a.state.p_pos for a in world.agents]))
        out_v.append(np.stack([a.state.p_vel for a in world.agents]))
    return np.stack(out_p), np.stack(out_v), np.stack(taken)


def np_ray_ranges(point, boxes, directions, max_range):
    """Distance from ``point`` along each unit direction to the first box, capped at ``max_range``."""
    out = []
    for d in np.asarray(directions, dtype=np.float64):
        best = max_range
        for x0, y0, x1, y1 in np.asarray(boxes, dtype=np.float64):
            t_near, t_far = -np.inf, np.inf
            hit = True
            for axis, (lo, hi) in enumerate(((x0, x1), (y0, y1))):
                if d[axis] == 0.0:
                    if not lo < point[axis] < hi:
                        hit = False
                    continue
                t1, t2 = (lo - point[axis]) / d[axis], (hi - point[axis]) / d[axis]
                t_near, t_far = max(t_near, min(t1, t2)), min(t_far, max(t1, t2))
            if hit and t_near <= t_far and t_far > 0:
                best = min(best, max(t_near, 0.0))
        out.append(best)
    return np.array(out)
