"""A PettingZoo ``ParallelEnv`` view of one navigation environment.

:class:`NavigationParallelEnv` drives a :class:`~torchrl_damac.envs.navigation.NavigationEnv` with
``num_envs=1``, so it runs exactly the same physics, observations, rewards, episode limit and seeding
as the batched TorchRL environment: ``make_parallel_env(s, seed=k)`` and ``make_env(s, num_envs=1,
seed=k)`` produce the same episode for the same actions.

PettingZoo's conventions:

* agents ``"agent_0" .. "agent_{n-1}"``, each with a ``Discrete(5)`` action space (no-op, -x, +x, -y,
  +y) and a ``Box`` observation space of ``obs_dim`` float32 values (layout in
  :mod:`torchrl_damac.envs.world`); spaces are built once and the same objects returned every call;
* ``step`` takes one action per live agent and returns per-agent dicts; rewards are Python floats,
  ``terminations`` are always ``False`` (nothing ends an episode early) and ``truncations`` turn
  ``True`` for every agent at ``max_steps``, after which ``agents`` is empty until ``reset``;
* ``infos[agent]`` holds the agent's ``position`` and ``goal`` (float32 ``[2]``, world coordinates);
* ``reset(seed=k)`` reseeds, ``reset()`` continues the random stream;
* ``render()`` returns a uint8 ``[H, W, 3]`` frame when ``render_mode="rgb_array"``;
* ``state()`` is the float32 vector ``[positions (n x 2), velocities (n x 2), goals (n x 2)]``.

The module-level :func:`parallel_env` and :func:`env` factories follow PettingZoo's naming (``env`` is
the AEC version through ``parallel_to_aec``; ``max_cycles`` is the episode length), so PettingZoo's
test suites and TorchRL's ``PettingZooWrapper`` accept the view as they accept MPE's environments.
"""
from __future__ import annotations

import numbers
import warnings

import gymnasium
import numpy as np
import torch
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec
from tensordict import TensorDict

from ..scenario import Scenario
from .navigation import NavigationEnv, make_env
from .world import N_ACTIONS

__all__ = ["NavigationParallelEnv", "make_parallel_env", "parallel_env", "env"]

_RENDER_MODES = ("rgb_array",)


class NavigationParallelEnv(ParallelEnv):
    """PettingZoo ``ParallelEnv`` over one navigation environment.

    Args:
        scenario: ``"crossing_corridor"``, ``"bottleneck"`` or a :class:`Scenario`.
        render_mode: ``None`` or ``"rgb_array"``.
        seed: seeds the first episode (``reset(seed=...)`` reseeds).
        **overrides: the options of :func:`~torchrl_damac.envs.navigation.make_env` (``dtype``,
            ``integrator``, ``max_speed``, ``n_rays``, ...) and :class:`Scenario` fields
            (``n_agents``, ``max_steps``, ``reward``, ...), except ``num_envs`` (always 1) and
            ``domain_knowledge`` (append ``AStarLambda`` to the TorchRL env instead).

    Example:
        >>> env = NavigationParallelEnv("bottleneck", seed=0)
        >>> obs, infos = env.reset()
        >>> obs["agent_0"].shape, obs["agent_0"].dtype
        ((18,), dtype('float32'))
        >>> obs, rewards, terminations, truncations, infos = env.step({a: 2 for a in env.agents})
    """

    def __init__(self, scenario: Scenario | str, *, render_mode: str | None = None, seed: int | None = None,
                 **overrides):
        if render_mode is not None and render_mode not in _RENDER_MODES:
            raise ValueError(
                f"render_mode {render_mode!r} is not supported; allowed are None and {list(_RENDER_MODES)}"
            )
        for name in ("num_envs", "domain_knowledge", "lambda_kwargs", "device"):
            if name in overrides:
                raise ValueError(
                    f"option {name!r} is not available for the PettingZoo view (it runs one environment "
                    f"on the CPU without transforms); use torchrl_damac.make_env for it"
                )
        nav = make_env(scenario, num_envs=1, seed=seed, **overrides)
        if not isinstance(nav, NavigationEnv):  # make_env only wraps with domain_knowledge, refused above
            raise TypeError(f"expected a NavigationEnv from make_env, got {type(nav).__name__}")
        self._env = nav
        self.scenario = nav.scenario
        self.render_mode = render_mode
        n = self.scenario.n_agents
        self.possible_agents = [f"agent_{i}" for i in range(n)]
        self.agents: list[str] = []
        self.metadata = {"render_modes": list(_RENDER_MODES), "name": f"{self.scenario.name}_v0",
                         "is_parallelizable": True}
        self._action_spaces = {a: gymnasium.spaces.Discrete(N_ACTIONS) for a in self.possible_agents}
        low, high = self._observation_bounds()
        self._observation_spaces = {
            a: gymnasium.spaces.Box(low, high, dtype=np.float32) for a in self.possible_agents
        }
        x0, y0, x1, y1 = self.scenario.bounds
        xy_low, xy_high = np.tile([x0, y0], n), np.tile([x1, y1], n)
        inf = np.full(2 * n, np.inf)
        self.state_space = gymnasium.spaces.Box(
            np.concatenate([xy_low, -inf, xy_low]).astype(np.float32),
            np.concatenate([xy_high, inf, xy_high]).astype(np.float32), dtype=np.float32,
        )
        self._last = None  # the latest TorchRL output (reset or step), batch [1]

    # ------------------------------------------------------------------ spaces
    def _observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-entry bounds of the observation (layout in :mod:`torchrl_damac.envs.world`).

        Velocities are unbounded; positions lie in the world bounds; goal and other agents' offsets lie
        within plus or minus the world size; wall ranges, scaled by the sensor range, in [0, 1].
        """
        n, dim = self.scenario.n_agents, self._env.observation_spec["agents", "observation"].shape[-1]
        x0, y0, x1, y1 = self.scenario.bounds
        size = np.array([x1 - x0, y1 - y0])
        n_offsets = n  # the goal's offset, then the n - 1 other agents' offsets
        low = np.concatenate([[-np.inf, -np.inf], [x0, y0], np.tile(-size, n_offsets)])
        high = np.concatenate([[np.inf, np.inf], [x1, y1], np.tile(size, n_offsets)])
        n_rays = dim - low.size
        low = np.concatenate([low, np.zeros(n_rays)])
        high = np.concatenate([high, np.ones(n_rays)])
        return low.astype(np.float32), high.astype(np.float32)

    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        return self._observation_spaces[self._check_agent(agent)]

    def action_space(self, agent: str) -> gymnasium.spaces.Discrete:
        return self._action_spaces[self._check_agent(agent)]

    def _check_agent(self, agent) -> str:
        if agent not in self._action_spaces:
            raise ValueError(f"unknown agent {agent!r}; the agents are {self.possible_agents}")
        return agent

    # ------------------------------------------------------------- reset/step
    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start an episode; ``seed`` reseeds the env's generator. Returns ``(observations, infos)``."""
        if seed is not None:
            self._env.set_seed(int(seed))
        self._last = self._env.reset()
        self.agents = self.possible_agents[:]
        return self._observations(), self._infos()

    def step(self, actions: dict):
        """Advance all agents by one step.

        Args:
            actions: ``{agent: int in [0, 5)}`` for every live agent (Python or NumPy integers, or 0-d
                integer arrays).

        Returns:
            ``(observations, rewards, terminations, truncations, infos)``, dicts over the agents.
        """
        if self._last is None:
            raise RuntimeError("step() needs an episode; call reset() first")
        if not self.agents:
            raise RuntimeError(
                "the episode is over (every agent was truncated at max_steps); call reset() first"
            )
        action = torch.as_tensor(self._action_indices(actions), dtype=torch.int64).reshape(1, -1)
        td = TensorDict({"agents": TensorDict({"action": action}, batch_size=(1, len(self.possible_agents)))},
                        batch_size=(1,))
        self._last = self._env.step(td).get("next")
        reward = self._last.get(("agents", "reward"))[0, :, 0].tolist()
        truncated = bool(self._last.get("truncated")[0, 0])
        obs, infos = self._observations(), self._infos()
        rewards = dict(zip(self.possible_agents, reward))
        terminations = dict.fromkeys(self.possible_agents, False)
        truncations = dict.fromkeys(self.possible_agents, truncated)
        if truncated:
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    def _action_indices(self, actions) -> list[int]:
        if not isinstance(actions, dict):
            raise TypeError(f"actions must be a dict {{agent: action}}, got {type(actions).__name__}")
        unknown = sorted(set(actions) - set(self.possible_agents), key=str)
        if unknown:
            raise ValueError(f"actions for unknown agent(s) {unknown}; the agents are {self.possible_agents}")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"actions are missing for agent(s) {missing}; every live agent needs one action")
        out = []
        for agent in self.possible_agents:
            a = actions[agent]
            if isinstance(a, (np.ndarray, torch.Tensor)) and a.ndim == 0:
                a = a.item()
            if isinstance(a, (bool, np.bool_)) or not isinstance(a, numbers.Integral):
                raise TypeError(
                    f"action of {agent} must be an integer in [0, {N_ACTIONS}), got {a!r} "
                    f"of type {type(a).__name__}"
                )
            if not 0 <= int(a) < N_ACTIONS:
                raise ValueError(
                    f"action {int(a)} of {agent} is out of range; actions are integers in [0, {N_ACTIONS}): "
                    f"0 no-op, 1 -x, 2 +x, 3 -y, 4 +y"
                )
            out.append(int(a))
        return out

    def _observations(self) -> dict[str, np.ndarray]:
        obs = self._last.get(("agents", "observation"))[0].detach().cpu().numpy().astype(np.float32)
        return {agent: obs[i] for i, agent in enumerate(self.possible_agents)}

    def _infos(self) -> dict[str, dict]:
        position = self._last.get(("agents", "position"))[0].detach().cpu().numpy().astype(np.float32)
        goal = self._last.get(("agents", "goal"))[0].detach().cpu().numpy().astype(np.float32)
        return {
            agent: {"position": position[i], "goal": goal[i]} for i, agent in enumerate(self.possible_agents)
        }

    # --------------------------------------------------------- state, render
    def state(self) -> np.ndarray:
        """``[positions, velocities, goals]`` flattened: float32 ``[6 n]``."""
        if self._last is None:
            raise RuntimeError("state() needs an episode; call reset() first")
        agents = self._last.get("agents")
        velocity = agents.get("observation")[0, :, 0:2]  # own velocity, observation[0:2]
        parts = (agents.get("position")[0], velocity, agents.get("goal")[0])
        return torch.cat([p.reshape(-1) for p in parts]).detach().cpu().numpy().astype(np.float32)

    def render(self):
        """The current frame: uint8 ``[H, W, 3]`` in ``"rgb_array"`` mode, else ``None`` and a warning."""
        if self.render_mode is None:
            warnings.warn(
                "render() called without a render_mode; create the env with render_mode='rgb_array'"
            )
            return None
        return self._env.render(mode="rgb_array", env_index=0)

    def close(self):
        """Nothing to release (no window, no worker)."""


def make_parallel_env(scenario: Scenario | str, **kw) -> NavigationParallelEnv:
    """A PettingZoo ``ParallelEnv`` of one navigation environment (see :class:`NavigationParallelEnv`).

    ``kw``: ``render_mode``, ``seed`` and the options of :func:`~torchrl_damac.envs.navigation.make_env`.
    """
    return NavigationParallelEnv(scenario, **kw)


def parallel_env(scenario: Scenario | str = "bottleneck", max_cycles: int | None = None,
                 render_mode: str | None = None, **kw) -> NavigationParallelEnv:
    """PettingZoo-style factory: ``max_cycles`` sets the episode length (the scenario's ``max_steps``)."""
    if max_cycles is not None:
        kw["max_steps"] = max_cycles
    return NavigationParallelEnv(scenario, render_mode=render_mode, **kw)


def env(scenario: Scenario | str = "bottleneck", max_cycles: int | None = None,
        render_mode: str | None = None, **kw):
    """The AEC version of :func:`parallel_env`, through PettingZoo's ``parallel_to_aec``."""
    return parallel_to_aec(parallel_env(scenario, max_cycles=max_cycles, render_mode=render_mode, **kw))
