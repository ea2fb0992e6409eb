"""A VMAS task as the training app runs it: ``damac-train env=vmas env.scenario=give_way``.

* :func:`make_vmas_task_env`: VMAS's scenario in TorchRL's ``VmasEnv`` with discrete actions, episodes of a
  fixed length (TorchRL's ``StepCounter`` marks the limit ``truncated``, so the critics bootstrap through
  it, as on our own scenarios) and :class:`~torchrl_damac.integrations.vmas.VmasLambda` writing lambda,
  the positions and the goals, under the group ``"agents"``;
* :class:`VmasTask`: what the app reads of the task where it reads a
  :class:`~torchrl_damac.scenario.Scenario` of ours: the agent count, the episode length, the radii that
  decide success (an agent within its goal's radius, VMAS's own test) and collisions, and the walls the
  heatmaps and GIFs draw (:func:`vmas_task`).

What differs from our scenarios (``docs/guide/lambda_any_env.md``, "VMAS from the app"):

* every VMAS env of a process draws its episodes from one random state (``Environment.vmas_random_state``,
  which ``set_seed`` reseeds), so the app builds and runs its evaluation env inside
  :func:`keep_vmas_stream`: an evaluation neither reseeds the training episodes nor sets them by
  ``train.eval_seed``. Seeds side by side (``train.num_seeds``) are one env, so one stream: replica ``r``
  starts from the networks of seed ``seed + r`` but not from its episodes;
* a checkpoint holds no simulator state: a resumed run continues the networks, optimisers, replay and
  counters exactly, and its next episodes are new draws;
* the app's episodes all last ``max_steps``. A scenario that ends its own episodes (``passage`` once every
  agent is at its goal, ``give_way`` with ``done_on_completion=True``) runs with
  ``ignore_scenario_done=True``: :class:`DropScenarioDone` clears the scenario's end, the agents go on (at
  their goals, where these scenarios' distance rewards are 0), and the episode ends at ``max_steps``.
"""
from __future__ import annotations

import contextlib
import copy
from dataclasses import dataclass

from tensordict import TensorDictBase
from torchrl.envs import Transform

from ..domain.walls import Segment
from ..scenario import Box
from .vmas import VmasLambda, _simulator, _vmas

__all__ = ["DropScenarioDone", "GROUP", "VmasTask", "keep_vmas_stream", "make_vmas_task_env", "vmas_task"]

#: the agent group the app's algorithms read (``("agents", "observation")``, ...)
GROUP = "agents"


@dataclass(frozen=True)
class VmasTask:
    """A VMAS scenario, described as the training app reads a :class:`~torchrl_damac.scenario.Scenario`.

    Attributes:
        name: the VMAS scenario's name.
        n_agents, max_steps: the group's agents and the episode length.
        agent_radius: the largest agent's radius (collisions: centres closer than twice it).
        goal_radius: the smallest goal's radius: an agent closer than it to its goal is at its goal (VMAS's
            test in ``give_way``, ``passage``...).
        bounds: the wall map's ``(x_min, y_min, x_max, y_max)``.
        wall_boxes: the axis-aligned walls (as VmasLambda's map grows them by VMAS's contact margin);
            ``wall_segments``: the walls of other directions.
        routes: none (VMAS places agents and goals itself; nothing to outline on the map).
    """

    name: str
    n_agents: int
    max_steps: int
    agent_radius: float
    goal_radius: float
    bounds: Box
    wall_boxes: tuple[Box, ...]
    wall_segments: tuple[Segment, ...] = ()
    routes: tuple = ()


@contextlib.contextmanager
def keep_vmas_stream():
    """Run the block on a copy of VMAS's process-wide random state and put the state back after it: what
    the block builds, seeds and resets (an evaluation env) leaves the other VMAS envs' episodes as they
    were."""
    from vmas.simulator.environment.environment import Environment

    state = Environment.vmas_random_state  # [torch state, numpy state, python state], shared by every env
    saved = copy.deepcopy(state)
    try:
        yield
    finally:
        state[:] = saved  # in place: VMAS's decorators hold this list


class DropScenarioDone(Transform):
    """Clear the base env's own end of episode at every step: ``("next", "done")`` and
    ``("next", "terminated")`` (``[B, 1]``, VMAS's ``done()``) become False, so that a ``StepCounter`` after
    this transform ends every episode at its ``max_steps`` (``truncated``) and parallel envs stay in
    lockstep. For a scenario whose own end means "every agent is at its goal" (``passage``), running on
    changes little: an agent that stays at its goal earns no distance reward there.
    """

    def __init__(self, done_keys=("done", "terminated")):
        super().__init__(in_keys=[], out_keys=[])
        self.done_keys = tuple(done_keys)

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        for key in self.done_keys:
            next_tensordict.set(key, next_tensordict.get(key).zero_())
        return next_tensordict

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        return tensordict


def vmas_task(env) -> VmasTask:
    """The :class:`VmasTask` of an env made by :func:`make_vmas_task_env` (read from its ``VmasLambda``
    and ``StepCounter``)."""
    from torchrl.envs import StepCounter

    transforms = list(getattr(env, "transform", ()))
    lam = next((t for t in transforms if isinstance(t, VmasLambda)), None)
    counter = next((t for t in transforms if isinstance(t, StepCounter)), None)
    if lam is None or counter is None:
        raise TypeError("vmas_task needs an env of make_vmas_task_env (a VmasEnv with a StepCounter and a "
                        f"VmasLambda), got {type(env).__name__}")
    core, _ = _vmas()
    world_agents = _simulator(env).world.agents
    agents = [world_agents[i] for i in lam._agents]
    goal_radii = [a.goal.shape.radius for a in agents
                  if isinstance(getattr(getattr(a, "goal", None), "shape", None), core.Sphere)]
    wall_map = lam.field.scenario
    boxes, segments = list(wall_map.boxes), []
    for segment in wall_map.segments:
        box = segment.axis_box()
        (boxes.append(box) if box is not None else segments.append(segment))
    return VmasTask(
        name=lam.scenario_name, n_agents=len(agents), max_steps=int(counter.max_steps),
        agent_radius=float(wall_map.agent_radius),
        goal_radius=float(min(goal_radii)) if goal_radii else float(wall_map.agent_radius),
        bounds=tuple(float(v) for v in wall_map.bounds), wall_boxes=tuple(boxes),
        wall_segments=tuple(segments))


def make_vmas_task_env(scenario: str, num_envs: int, *, max_steps: int, seed: int | None = None,
                       device="cpu", scenario_kwargs: dict | None = None, lambda_kwargs: dict | None = None,
                       ignore_scenario_done: bool = False):
    """``TransformedEnv(VmasEnv(scenario, continuous_actions=False), Compose(StepCounter(max_steps),
    VmasLambda(write_positions=True)))``: the training app's VMAS env.

    Args:
        scenario: a VMAS scenario name (``"give_way"``, ``"passage"``...).
        num_envs: parallel environments; ``max_steps``: the episode length (``truncated`` after it).
        ignore_scenario_done: put :class:`DropScenarioDone` before the ``StepCounter``: the scenario's own
            end of episode is cleared and every episode lasts ``max_steps``.
        seed, device: VmasEnv's; ``scenario_kwargs``: the scenario's own options (VMAS's ``**kwargs``).
        lambda_kwargs: :class:`~torchrl_damac.integrations.vmas.VmasLambda`'s options (``cell_size``,
            ``connectivity``, ``floor``...).

    Raises:
        ValueError: an unknown scenario (the message lists VMAS's), a scenario whose agents are not one
            group ``"agents"``, or VmasLambda's errors (a goal inside a wall...).
        ImportError: VMAS is not installed (with what to install).
    """
    _vmas()
    from torchrl.envs import Compose, StepCounter, TransformedEnv
    from torchrl.envs.libs.vmas import VmasEnv

    known = sorted(VmasEnv.available_envs)
    if scenario not in known:
        raise ValueError(f"unknown VMAS scenario {scenario!r}; VMAS's scenarios are {known}")
    base = VmasEnv(scenario, num_envs=num_envs, device=device, seed=seed, continuous_actions=False,
                   max_steps=None, **(scenario_kwargs or {}))
    if list(base.group_map) != [GROUP]:
        raise ValueError(f"VMAS scenario {scenario!r} has the agent groups {sorted(base.group_map)}; the "
                         f"training app trains one group named {GROUP!r} (VMAS's default grouping)")
    lam = VmasLambda(base, write_positions=True, **(lambda_kwargs or {}))
    drop = [DropScenarioDone()] if ignore_scenario_done else []
    return TransformedEnv(base, Compose(*drop, StepCounter(max_steps=max_steps), lam))
