"""The native, batched TorchRL multi-agent environment over a :class:`NavigationWorld`.

Keys (group ``"agents"``, batch ``[num_envs]``), as in the public contract:

* ``("agents", "observation")`` float ``[B, n, obs_dim]`` (layout: :mod:`torchrl_damac.envs.world`)
* ``("agents", "position")``, ``("agents", "goal")`` float ``[B, n, 2]``
* ``("agents", "action")`` int64 ``[B, n]`` in ``[0, 5)``: no-op, -x, +x, -y, +y
* ``("agents", "reward")`` float ``[B, n, 1]``
* ``"done"``, ``"terminated"``, ``"truncated"`` bool ``[B, 1]``; the episode limit is ``truncated``,
  and nothing terminates an episode earlier.
"""
from __future__ import annotations

import dataclasses
import inspect

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Categorical, Composite, Unbounded
from torchrl.envs import EnvBase, TransformedEnv

from ..domain import AStarLambda
from ..scenario import Scenario, get_scenario
from .physics import MPEConstants
from .render import render_frames
from .world import N_ACTIONS, NavigationWorld

__all__ = ["NavigationEnv", "make_env"]


class NavigationEnv(EnvBase):
    """Crossing Corridor, Bottleneck or any :class:`Scenario` as a batched TorchRL env.

    Args:
        scenario: a :class:`Scenario` or a registered name.
        num_envs: number of environments stepped together (``batch_size=[num_envs]``).
        device: torch device of all tensors.
        seed: seeds the env's generator (``env.set_seed`` reseeds).
        dtype: ``torch.float32`` (default) or ``torch.float64`` (oracle tests).
        integrator: ``"velocity_first"`` (default: original MPE and MAAC's fork, which the paper's
            code was built on; semi-implicit Euler) or ``"position_first"`` (mpe2).
        max_speed: optional speed cap (MPE ``max_speed``); ``None`` as in MPE's default entity.
        n_rays, sensor_range, sensor_resolution: wall-range sensors, see :class:`NavigationWorld`.
        compile_step: wrap the raw physics step in ``torch.compile``, which fuses its elementwise ops
            into a few kernels (``python -m benchmarks.env_throughput`` measures eager against
            compiled; the first step compiles for a few seconds). TorchRL's own ``compile=`` (whole
            ``step_and_maybe_reset``) also works on top.
        separate_spawns: redraw starts until no two agents overlap (default ``True``). With
            ``False`` starts are independent uniform draws, as in MPE, and about 14% of Bottleneck and
            40% of Crossing Corridor resets begin with two discs closer than ``2 r`` (a property of the
            spawn areas; ``tests/envs/test_spawns.py`` checks both shares): an unearned collision
            penalty and a contact impulse at step one.
    """

    batch_locked = True

    def __init__(
        self,
        scenario: Scenario | str,
        num_envs: int = 1,
        device="cpu",
        seed: int | None = None,
        *,
        dtype: torch.dtype = torch.float32,
        integrator: str = "velocity_first",
        max_speed: float | None = None,
        n_rays: int = 8,
        sensor_range: float = 1.0,
        sensor_resolution: float = 0.02,
        compile_step: bool = False,
        separate_spawns: bool = True,
    ):
        if isinstance(num_envs, bool) or int(num_envs) != num_envs or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if dtype not in (torch.float32, torch.float64):
            raise ValueError(f"dtype must be torch.float32 or torch.float64, got {dtype!r}")
        device = torch.device(device)
        if device.type == "cuda" and not torch.cuda.is_available():
            raise ValueError(f"device {device} is not available here (torch.cuda.is_available() is False)")
        super().__init__(device=device, batch_size=torch.Size([int(num_envs)]))
        self.scenario = get_scenario(scenario)
        constants = MPEConstants(integrator=integrator, max_speed=max_speed)
        self.world = NavigationWorld(
            self.scenario, constants, n_rays=n_rays, sensor_range=sensor_range,
            sensor_resolution=sensor_resolution, device=device, dtype=dtype,
        )
        self.dtype = dtype
        self.separate_spawns = bool(separate_spawns)
        self.n_agents = n = self.scenario.n_agents
        self._raw_step = torch.compile(self.world.step, dynamic=False) if compile_step else self.world.step
        self._make_specs()
        B = self.batch_size
        # rows x, y, vx, vy, gx, gy, each a contiguous [n, B] plane (see envs/physics.py for why)
        self.state = torch.zeros(6, n, *B, device=device, dtype=dtype)
        self._goal = torch.zeros(*B, n, 2, device=device, dtype=dtype)  # [B, n, 2] copy of (gx, gy)
        self.steps = torch.zeros(*B, dtype=torch.int64, device=device)
        self._generator = torch.Generator(device=device)
        # k > 1: every reset draws B/k episodes and repeats them k times, block after block (the same
        # evaluation episodes for k replicas of a policy side by side; see train/replicas.py)
        self.repeat_episodes = 1
        self._restored = False
        self._set_seed(seed)

    # ------------------------------------------------------------------ specs
    def _make_specs(self) -> None:
        n, d, dev = self.n_agents, self.world.obs_dim, self.device
        f = dict(dtype=self.dtype, device=dev)
        self.full_observation_spec_unbatched = Composite(
            agents=Composite(
                observation=Unbounded(shape=(n, d), **f),
                position=Unbounded(shape=(n, 2), **f),
                goal=Unbounded(shape=(n, 2), **f),
                shape=(n,),
            ),
        )
        self.full_action_spec_unbatched = Composite(
            agents=Composite(action=Categorical(N_ACTIONS, shape=(n,), dtype=torch.int64, device=dev),
                             shape=(n,))
        )
        self.full_reward_spec_unbatched = Composite(
            agents=Composite(reward=Unbounded(shape=(n, 1), **f), shape=(n,))
        )
        flag = dict(shape=(1,), dtype=torch.bool, device=dev)
        self.full_done_spec_unbatched = Composite(
            done=Categorical(2, **flag), terminated=Categorical(2, **flag), truncated=Categorical(2, **flag)
        )

    # ----------------------------------------------------------------- seeding
    def _set_seed(self, seed: int | None) -> None:
        if seed is None:
            seed = int(torch.empty((), dtype=torch.int64).random_().item())
        self._generator.manual_seed(int(seed) % (2**63))

    # ------------------------------------------------------------------ state
    @property
    def pos(self) -> torch.Tensor:
        """Agent centres ``[B, n, 2]`` (a new tensor)."""
        return self.state[0:2].permute(2, 1, 0).contiguous()

    @property
    def vel(self) -> torch.Tensor:
        """Agent velocities ``[B, n, 2]`` (a new tensor)."""
        return self.state[2:4].permute(2, 1, 0).contiguous()

    @property
    def goal(self) -> torch.Tensor:
        """Goals ``[B, n, 2]``."""
        return self._goal

    def _observe(self) -> torch.Tensor:
        return self.world.observe(*self.state.unbind(0))

    # ---------------------------------------------------------------- reset/step
    def _output(self, obs, position, reward=None, truncated=None) -> TensorDictBase:
        B, n = self.batch_size, self.n_agents
        agents = {"observation": obs, "position": position, "goal": self._goal}
        if reward is not None:
            agents["reward"] = reward.unsqueeze(-1)
        if truncated is None:
            truncated = torch.zeros(*B, 1, dtype=torch.bool, device=self.device)
        out = TensorDict(
            {
                "agents": TensorDict(agents, batch_size=(*B, n), device=self.device),
                "done": truncated.clone(),
                "terminated": torch.zeros_like(truncated),
                "truncated": truncated,
            },
            batch_size=B,
            device=self.device,
        )
        return out

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        B = self.batch_size[0]
        if self._restored:  # the first reset after restore() keeps the restored state
            self._restored = False
            return self._output(self._observe(), self.pos)
        k = self.repeat_episodes
        if B % k:
            raise ValueError(f"repeat_episodes={k} must divide the batch of {B} envs")
        # [B/k, n, 2] each
        start, goal = self.world.sample_episode(B // k, self._generator, separate=self.separate_spawns)
        if k > 1:
            start, goal = start.repeat(k, 1, 1), goal.repeat(k, 1, 1)  # [B, n, 2] each
        # [6, n, B]
        fresh = torch.cat((start, torch.zeros_like(start), goal), -1).permute(2, 1, 0).contiguous()
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(B)
        if mask is None:
            self.state = fresh.contiguous()
            self._goal = goal
            self.steps = torch.zeros_like(self.steps)
        else:
            self.state = torch.where(mask.view(1, 1, B), fresh, self.state)
            self._goal = torch.where(mask.view(B, 1, 1), goal, self._goal)
            self.steps = torch.where(mask, 0, self.steps)
        return self._output(self._observe(), self.pos)

    def _check_action(self, action) -> torch.Tensor:
        expected = (*self.batch_size, self.n_agents)
        if not isinstance(action, torch.Tensor):
            raise TypeError(f"('agents', 'action') must be a torch.Tensor, got {type(action).__name__}")
        if action.dtype not in (torch.int64, torch.int32, torch.int16, torch.int8, torch.uint8):
            raise TypeError(
                f"('agents', 'action') must hold integer action indices in [0, {N_ACTIONS}), got dtype "
                f"{action.dtype}; one-hot or continuous actions are not accepted"
            )
        if tuple(action.shape) != expected:
            raise ValueError(f"('agents', 'action') must have shape {list(expected)} (num_envs, n_agents), "
                             f"got {list(action.shape)}")
        lo, hi = int(action.min()), int(action.max())
        if lo < 0 or hi >= N_ACTIONS:
            bad = lo if lo < 0 else hi
            raise ValueError(f"action {bad} is out of range; actions are integers in [0, {N_ACTIONS}): "
                             f"0 no-op, 1 -x, 2 +x, 3 -y, 4 +y")
        return action.long()

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = self._check_action(tensordict.get(("agents", "action")))
        x, y, vx, vy, gx, gy = self.state.unbind(0)
        x, y, vx, vy, obs, reward = self._raw_step(x, y, vx, vy, gx, gy, action)
        self.state = torch.stack((x, y, vx, vy, gx, gy))
        self.steps = self.steps + 1
        truncated = (self.steps >= self.scenario.max_steps).unsqueeze(-1)
        return self._output(obs, torch.stack((x, y), -1).transpose(0, 1), reward, truncated)

    # --------------------------------------------------------------- rendering
    def render(self, mode: str = "rgb_array", env_index: int | None = None, pixels_per_unit: int = 64):
        """Frames of the current state as uint8 ``[B, H, W, 3]`` (or ``[H, W, 3]`` for one ``env_index``)."""
        if mode != "rgb_array":
            raise ValueError(f"render mode {mode!r} is not supported; allowed is 'rgb_array'")
        pos, goal = self.pos.detach().cpu().double().numpy(), self.goal.detach().cpu().double().numpy()
        if env_index is not None:
            return render_frames(self.scenario, pos[env_index:env_index + 1], goal[env_index:env_index + 1],
                                 pixels_per_unit)[0]
        return render_frames(self.scenario, pos, goal, pixels_per_unit)

    # --------------------------------------------------------- state injection
    def set_state(self, pos, vel=None, goal=None, steps=None) -> None:
        """Overwrite the physical state (tests, oracles, replays). Shapes ``[B, n, 2]`` / ``[B]``."""
        like = dict(device=self.device, dtype=self.dtype)
        shape = (*self.batch_size, self.n_agents, 2)
        pos = torch.as_tensor(pos, **like).reshape(shape)
        vel = self.vel if vel is None else torch.as_tensor(vel, **like).reshape(shape)
        goal = self._goal if goal is None else torch.as_tensor(goal, **like).reshape(shape)
        self.state = torch.cat((pos, vel, goal), -1).permute(2, 1, 0).contiguous()
        self._goal = goal.clone()
        if steps is not None:
            steps = torch.as_tensor(steps, device=self.device, dtype=torch.int64)
            self.steps = steps.reshape_as(self.steps).clone()

    def snapshot(self) -> dict:
        """Everything needed to continue exactly from here: state, goals, step counters, RNG."""
        return {"state": self.state.clone(), "goal": self._goal.clone(), "steps": self.steps.clone(),
                "generator": self._generator.get_state()}

    def restore(self, snapshot: dict) -> None:
        """Load a :meth:`snapshot`; the next full ``reset()`` returns this state instead of sampling.

        That lets a TorchRL collector, which resets its env when it is built, resume mid-run.
        """
        self.state = snapshot["state"].to(self.device, self.dtype).clone()
        self._goal = snapshot["goal"].to(self.device, self.dtype).clone()
        self.steps = snapshot["steps"].to(self.device).clone()
        self._generator.set_state(snapshot["generator"])
        self._restored = True

    def observation_now(self) -> TensorDictBase:
        """The reset-style output for the current (possibly injected) state."""
        return self._output(self._observe(), self.pos)


def make_env(
    scenario: Scenario | str,
    num_envs: int = 1,
    device="cpu",
    seed: int | None = None,
    *,
    domain_knowledge: bool = False,
    lambda_kwargs: dict | None = None,
    **overrides,
):
    """Build a batched navigation env.

    Args:
        scenario: ``"crossing_corridor"``, ``"bottleneck"`` or a :class:`Scenario`.
        num_envs, device, seed: see :class:`NavigationEnv`.
        domain_knowledge: append the :class:`~torchrl_damac.domain.AStarLambda` transform, which writes
            ``("agents", "lambda")``.
        lambda_kwargs: options of that transform.
        **overrides: :class:`NavigationEnv` options (``dtype``, ``integrator``, ``max_speed``, ``n_rays``,
            ``compile_step``, ``separate_spawns``, ...) and :class:`Scenario` fields (``n_agents``,
            ``max_steps``, ``reward``, ...).

    Returns:
        A TorchRL ``EnvBase`` (a ``TransformedEnv`` when ``domain_knowledge`` is set).
    """
    env_options = set(inspect.signature(NavigationEnv.__init__).parameters) - {"self", "scenario"}
    scenario_fields = {f.name for f in dataclasses.fields(Scenario)} - {"name"}
    unknown = sorted(set(overrides) - env_options - scenario_fields)
    if unknown:
        raise ValueError(
            f"unknown option(s) {unknown} for make_env; "
            f"env options are {sorted(env_options - {'num_envs', 'device', 'seed'})}"
            f", scenario fields are {sorted(scenario_fields)}"
        )
    scenario_over = {k: v for k, v in overrides.items() if k in scenario_fields}
    env_over = {k: v for k, v in overrides.items() if k in env_options}
    env = NavigationEnv(get_scenario(scenario, **scenario_over), num_envs=num_envs, device=device, seed=seed,
                        **env_over)
    if domain_knowledge:
        env = TransformedEnv(env, AStarLambda(env.scenario, **(lambda_kwargs or {})))
    elif lambda_kwargs:
        raise ValueError(
            "lambda_kwargs given but domain_knowledge=False; set domain_knowledge=True to use them"
        )
    return env
