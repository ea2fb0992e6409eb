"""Build the run's TorchRL objects from a :class:`RunConfig`: the scenario, the envs, the replay buffer.
(The networks, loss and optimisers are the algorithm's: :func:`torchrl_damac.algorithms.build_algorithm`.)"""
from __future__ import annotations

from pathlib import Path

from torchrl.data import LazyTensorStorage, RandomSampler, TensorDictReplayBuffer

from ..envs import Scenario, get_scenario, make_env
from .config import CUSTOM, RunConfig

__all__ = ["build_env", "build_buffer", "build_scenario", "scenario_overrides"]


def scenario_overrides(cfg: RunConfig) -> dict:
    """The scenario fields a config changes (``max_steps``, ``n_agents``)."""
    over = {}
    if cfg.env.max_steps is not None:
        over["max_steps"] = cfg.env.max_steps
    if cfg.env.n_agents is not None:
        over["n_agents"] = cfg.env.n_agents
    return over


def build_scenario(cfg: RunConfig) -> Scenario:
    """The config's :class:`Scenario`: a registered one with ``env.*`` overrides, or ``env=custom``'s map file.

    Raises:
        ValueError: naming the config key, for a missing or unreadable map file, routes that are
            missing or name an area the map lacks, a custom map without ``env.n_agents`` or
            ``env.max_steps``, or a bad map (unknown character, unequal rows).
    """
    e = cfg.env
    over = scenario_overrides(cfg)
    if e.agent_radius is not None:
        over["agent_radius"] = e.agent_radius
    if e.name != CUSTOM:
        return get_scenario(e.name, **over)
    if e.map_file is None:
        raise ValueError(f"config env.map_file=None is not allowed with env={CUSTOM}: give the path of an ASCII map "
                         "('#' wall, '.' free, letters name areas), e.g. env.map_file=docs/maps/two_doors.txt")
    path = Path(e.map_file).expanduser()
    if not path.is_file():
        raise ValueError(f"config env.map_file={e.map_file!r} is not allowed: no such file (from {Path.cwd()})")
    for key in ("n_agents", "max_steps"):
        if getattr(e, key) is None:
            raise ValueError(f"config env.{key} is required with env={CUSTOM} (a map file has no default), "
                             f"e.g. env.{key}={dict(n_agents=2, max_steps=100)[key]}")
    routes = e.routes or []
    if not routes or any(len(r) != 2 or not all(isinstance(c, str) and len(c) == 1 for c in r) for r in routes):
        raise ValueError(f"config env.routes={e.routes!r} is not allowed: give [spawn letter, goal letter] pairs "
                         "of the map's areas, e.g. env.routes='[[S,G]]'")
    over.setdefault("agent_radius", 0.075)
    try:
        return Scenario.from_ascii(path.stem, path.read_text(), routes=[tuple(r) for r in routes],
                                   cell_size=e.cell_size, **over)
    except ValueError as err:
        raise ValueError(f"config env.map_file={e.map_file!r}: {err}") from None


def build_env(cfg: RunConfig, num_envs: int, seed: int):
    """The batched scenario env with the lambda transform (always on: beta = 0 still logs lambda)."""
    lambda_kwargs = {"connectivity": cfg.env.lambda_connectivity, "floor": cfg.env.lambda_floor}
    if cfg.env.lambda_resolution is not None:
        lambda_kwargs["resolution"] = cfg.env.lambda_resolution
    return make_env(
        build_scenario(cfg), num_envs=num_envs, device=cfg.device, seed=seed, domain_knowledge=True,
        lambda_kwargs=lambda_kwargs, integrator=cfg.env.integrator, compile_step=cfg.env.compile_step,
        separate_spawns=cfg.env.separate_spawns,
    )


def build_buffer(cfg: RunConfig) -> TensorDictReplayBuffer:
    """Uniform replay with replacement (as MAAC samples), stored in memory."""
    return TensorDictReplayBuffer(
        storage=LazyTensorStorage(cfg.train.buffer_size, device=cfg.device),
        sampler=RandomSampler(),
        batch_size=cfg.train.batch_size,
    )
