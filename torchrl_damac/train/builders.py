"""Build the run's TorchRL objects from a :class:`RunConfig`: the scenario, the envs, the replay buffer.
(The networks, loss and optimisers are the algorithm's: :func:`torchrl_damac.algorithms.build_algorithm`.)"""
from __future__ import annotations

import contextlib
from pathlib import Path

from torchrl.data import LazyTensorStorage, RandomSampler, TensorDictReplayBuffer

from ..envs import make_env
from ..envs.navigation import NavigationEnv
from ..scenario import REQUIRED_SETTINGS, SCENARIOS, Scenario, parse_map
from .config import CUSTOM, VMAS, RunConfig

__all__ = ["build_env", "build_buffer", "build_scenario", "env_snapshot", "is_vmas", "restore_env",
           "scenario_of", "scenario_overrides", "separate_episode_stream"]

#: the ``env.*`` keys that override a map file's header (``None``: the header's value)
MAP_KEYS = ("n_agents", "max_steps", "routes", "agent_radius", "cell_size")


def scenario_overrides(cfg: RunConfig) -> dict:
    """The map settings a config changes (``env.max_steps``, ``env.n_agents``, ... that are not null)."""
    return {key: getattr(cfg.env, key) for key in MAP_KEYS if getattr(cfg.env, key) is not None}


def build_scenario(cfg: RunConfig) -> Scenario:
    """The config's :class:`Scenario`: the map file of ``env.name`` (a map of the package) or of
    ``env.map_file`` (``env=custom``), its header's settings overridden by the ``env.*`` keys that are set.

    Raises:
        ValueError: naming the config key, for a missing or unreadable map file, a setting that neither
            the map's header nor the config gives, routes that name an area the map lacks, or a bad map
            file (a bad header line, an unknown character, unequal rows: with its line).
    """
    e = cfg.env
    over = scenario_overrides(cfg)
    if e.name != CUSTOM:
        path, key, where = SCENARIOS[e.name], f"env.name={e.name!r}", f"with env.name={e.name}"
    elif e.map_file is None:
        raise ValueError(f"config env.map_file=None is not allowed with env={CUSTOM}: give the path of a map "
                         "file (a header of settings, then an ASCII map: '#' wall, '.' free, letters name "
                         "areas), e.g. env.map_file=docs/maps/two_doors.txt")
    else:
        path, key, where = Path(e.map_file).expanduser(), f"env.map_file={e.map_file!r}", f"with env={CUSTOM}"
        if not path.is_file():
            raise ValueError(f"config env.map_file={e.map_file!r} is not allowed: no such file "
                             f"(from {Path.cwd()})")
    source = f"map file {(path.name if e.name != CUSTOM else e.map_file)!r}"
    try:
        text = path.read_text()
        parsed = parse_map(text, source)
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise ValueError(f"config {key}: {err}") from None
    for setting in REQUIRED_SETTINGS:
        if setting not in over and setting not in parsed.settings:
            example = {"n_agents": "2", "max_steps": "100", "routes": "S->G"}[setting]
            value = {"routes": "'[[S,G]]'"}.get(setting, example)
            raise ValueError(f"config env.{setting} is required {where}: the {source} has no "
                             f"'# {setting}: {example}' header line (add it above the map, or give "
                             f"env.{setting}={value})")
    if "routes" in over:
        routes = e.routes
        if not routes or any(not isinstance(r, (list, tuple)) or len(r) != 2
                             or not all(isinstance(c, str) and len(c) == 1 for c in r) for r in routes):
            raise ValueError(f"config env.routes={e.routes!r} is not allowed: give [spawn letter, goal "
                             "letter] pairs of the map's areas, e.g. env.routes='[[S,G]]', or null for the "
                             "map's own")
        for route in routes:
            for letter in route:
                if letter not in parsed.areas:
                    raise ValueError(f"config env.routes={e.routes!r} is not allowed: route {tuple(route)!r} "
                                     f"names area {letter!r}, but the map has areas {list(parsed.areas)}")
    try:
        return Scenario.from_map(path.stem, text, source=source, **over)
    except ValueError as err:
        given = "".join(f" env.{k}={v!r}" for k, v in over.items())
        raise ValueError(f"config {key}{given}: {err}") from None


def build_env(cfg: RunConfig, num_envs: int, seed: int):
    """The batched scenario env with the lambda transform (always on: beta = 0 still logs lambda): one of
    our scenarios, or with ``env.name=vmas`` the VMAS scenario ``env.scenario``
    (:func:`~torchrl_damac.integrations.vmas_task.make_vmas_task_env`)."""
    lambda_kwargs = {"connectivity": cfg.env.lambda_connectivity, "floor": cfg.env.lambda_floor}
    if cfg.env.name == VMAS:
        from ..integrations.vmas_task import make_vmas_task_env

        return make_vmas_task_env(
            cfg.env.scenario, num_envs, max_steps=cfg.env.max_steps, seed=seed, device=cfg.device,
            scenario_kwargs=dict(cfg.env.scenario_kwargs), ignore_scenario_done=cfg.env.ignore_scenario_done,
            lambda_kwargs={**lambda_kwargs, "cell_size": cfg.env.lambda_resolution})
    if cfg.env.lambda_resolution is not None:
        lambda_kwargs["resolution"] = cfg.env.lambda_resolution
    return make_env(
        build_scenario(cfg), num_envs=num_envs, device=cfg.device, seed=seed, domain_knowledge=True,
        lambda_kwargs=lambda_kwargs, integrator=cfg.env.integrator, compile_step=cfg.env.compile_step,
        separate_spawns=cfg.env.separate_spawns,
    )


def is_vmas(env) -> bool:
    """Whether ``env`` (a run's env, :func:`build_env`) runs a VMAS scenario rather than one of ours."""
    return not isinstance(env.base_env, NavigationEnv)


def scenario_of(env):
    """What a run reads of its env's task: our :class:`Scenario`, or a VMAS scenario's
    :class:`~torchrl_damac.integrations.vmas_task.VmasTask` (agent count, episode length, radii, walls)."""
    if not is_vmas(env):
        return env.base_env.scenario
    from ..integrations.vmas_task import vmas_task

    return vmas_task(env)


def separate_episode_stream(vmas: bool):
    """A context in which building, seeding and running an env leaves the training env's episodes alone:
    VMAS's envs (``vmas``: ``cfg.env.name == "vmas"``, or :func:`is_vmas` of the env) share one random state
    (:func:`~torchrl_damac.integrations.vmas_task.keep_vmas_stream`); our envs each have their own generator
    (nothing to do)."""
    if not vmas:
        return contextlib.nullcontext()
    from ..integrations.vmas_task import keep_vmas_stream

    return keep_vmas_stream()


def env_snapshot(env):
    """The env's state for an exact resume (our envs' generator and episodes), or ``None`` for VMAS, whose
    simulator state a checkpoint does not hold (a resumed VMAS run draws new episodes)."""
    return None if is_vmas(env) else env.base_env.snapshot()


def restore_env(env, state) -> None:
    """Undo :func:`env_snapshot` (nothing to restore for VMAS)."""
    if state is not None and not is_vmas(env):
        env.base_env.restore(state)


def build_buffer(cfg: RunConfig) -> TensorDictReplayBuffer:
    """Uniform replay with replacement (as MAAC samples), stored in memory."""
    return TensorDictReplayBuffer(
        storage=LazyTensorStorage(cfg.train.buffer_size, device=cfg.device),
        sampler=RandomSampler(),
        batch_size=cfg.train.batch_size,
    )
