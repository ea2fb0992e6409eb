"""Typed configuration of a training run, validated before anything is built.

The dataclasses mirror ``conf/``: :class:`EnvConfig` is the ``env`` group (an entry per map file of
``torchrl_damac/envs/maps/``, which :func:`register_configs` stores, and ``conf/env/custom.yaml``),
``conf/algo/<name>.yaml`` fills the algorithm's own config (a subclass of
:class:`~torchrl_damac.algorithms.AlgoConfig`, in ``torchrl_damac/algorithms/<name>.py``),
``conf/logger/*.yaml`` :class:`LoggerConfig` and ``conf/experiment/*.yaml`` the :class:`TrainConfig` (under
``train``). They are registered with Hydra's ConfigStore as schemas, so a key that does not exist, or a
value of the wrong type, is an error at composition; :meth:`RunConfig.validate` then checks values.
Everything below ``train/`` takes these dataclasses, so a run can be configured without Hydra::

    cfg = RunConfig(env=EnvConfig(name="bottleneck"), train=TrainConfig(episodes=16))
    Trainer(cfg, run_dir="runs/demo").train()
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional

import torch

from ..algorithms import ALGORITHMS, AlgoConfig, DamacConfig, config_class
from ..scenario import MAPS_DIR, SCENARIOS

__all__ = ["AlgoConfig", "EnvConfig", "LoggerConfig", "RunConfig", "TrainConfig", "ALGORITHMS",
           "LOGGER_EXTRAS", "check_runnable", "register_configs", "run_dir_env", "run_schema",
           "to_run_config"]
#: ``env.name`` of a scenario read from ``env.map_file``
CUSTOM = "custom"
#: ``env.name`` of a VMAS scenario (``env.scenario``), trained through TorchRL's ``VmasEnv``
VMAS = "vmas"
#: the env keys of our own scenarios' maps and physics, and the value that leaves them alone: with env=vmas
#: another value is an error (VMAS has its own map and physics)
OWN_SCENARIO_KEYS = {"map_file": None, "routes": None, "n_agents": None, "agent_radius": None,
                     "cell_size": None, "integrator": "velocity_first", "compile_step": False,
                     "separate_spawns": True}
#: train.figures: which figures a run writes at its end
FIGURES = ("all", "rollout", "none")
#: logger.backend values that need an optional extra: the module they import and the extra that installs it
LOGGER_EXTRAS = {"tensorboard": ("tensorboard", "tensorboard"), "mlflow": ("mlflow", "mlflow")}
#: what TorchRL's loggers encode videos with (train.log_video); the CSVLogger saves tensors
VIDEO_NEEDS = {"tensorboard": "moviepy", "wandb": "moviepy", "mlflow": "torchcodec"}


@dataclass
class EnvConfig:
    """Scenario and environment options.

    ``name`` is a map of the package (``torchrl_damac/envs/maps/<name>.txt``: bottleneck, crossing_corridor,
    open_room, ...) or ``custom``, the map file at ``map_file``. A map file carries its own settings in its
    header (``# n_agents: 3``, ``# max_steps: 200``, ``# routes: S->G``, ...; ``docs/guide/maps.md``); the
    keys below that are ``None`` keep the header's value, any other value overrides it.
    """

    name: str = "bottleneck"  # a map of torchrl_damac/envs/maps/ (its file's stem) | custom (env.map_file)
    num_envs: int = 8  # parallel rollouts (the paper: 8)
    max_steps: Optional[int] = None  # episode length; None keeps the map's (400 / 200)
    n_agents: Optional[int] = None  # None keeps the map's (6 / 3)
    integrator: str = "velocity_first"  # velocity_first (original MPE) | position_first (mpe2)
    compile_step: bool = False  # torch.compile the physics step (pays off at many envs)
    separate_spawns: bool = True  # redraw overlapping starts (false: independent draws, as MPE)
    lambda_resolution: Optional[float] = None  # lambda grid cell side; None = the map's cell
    lambda_connectivity: int = 8  # 4 or 8
    lambda_floor: float = 0.5  # lambda at the largest path cost; 0.5 is Algorithm 2, 0 spreads it over [0, 1]
    # env=custom: the path of a map file (header and ASCII map: '#' wall, '.' free, letters name areas)
    map_file: Optional[str] = None
    # these override the map's header; None keeps it: [[spawn letter, goal letter], ...], the disc radius
    # and the side of one map character (world units)
    routes: Optional[List[List[str]]] = None
    agent_radius: Optional[float] = None  # None keeps the map's (0.075 in the paper's maps)
    cell_size: Optional[float] = None  # None keeps the map's (0.25 in the paper's maps)
    # env=vmas: a VMAS scenario (the vmas extra), its own options, and no map file
    scenario: Optional[str] = None  # give_way | passage | multi_give_way | ... (only with env.name=vmas)
    scenario_kwargs: Dict[str, Any] = field(default_factory=dict)  # VMAS's scenario options (**kwargs)
    # env=vmas: true clears the scenario's own end of episode (passage: every agent at its goal), so that
    # every episode lasts env.max_steps, as the training loop needs
    ignore_scenario_done: bool = False


@dataclass
class TrainConfig:
    """Budget and schedule; MAAC's counting (reference-facts, MAAC section)."""

    episodes: int = 10_000  # counted across all parallel rollouts
    # the off-policy schedule (DAMAC, MAAC, MADDPG); on-policy methods learn from each batch of
    # num_envs whole episodes and set their epochs in algo.*
    buffer_size: int = 1_000_000
    batch_size: int = 1024
    steps_per_update: int = 100  # env steps, counted across rollouts, between update cycles
    updates_per_cycle: int = 4  # gradient steps per cycle (critic and policies, then targets)
    # parallel steps per collector batch; must divide the episode length. None: the largest divisor
    # of the episode length up to 10 (10 for 200 and 400 steps, 5 for open_room's 25)
    steps_per_batch: Optional[int] = None
    eval_every: int = 200  # episodes between evaluations (0: only at the end)
    eval_episodes: int = 8  # greedy episodes per evaluation, on fixed seeds
    eval_seed: int = 12345
    checkpoint_every: int = 500  # episodes between checkpoints (0: only at the end)
    checkpoint_buffer: bool = True  # save the replay buffer with the checkpoint (exact resume)
    # snapshots kept besides checkpoint.pt (the latest, the only file with the replay buffer): the last k
    # checkpoints/episode_<N>.pt written at each checkpoint (0: none, -1: all); each resumable, into a new
    # run directory (off-policy: with an empty replay buffer)
    keep_checkpoints: int = 0
    # checkpoints/best.pt (and best.json: its episode and return) whenever a greedy evaluation's mean return
    # beats every earlier one of the run (the untrained policy's evaluation is not a candidate)
    keep_best: bool = False
    # each evaluation's first greedy episode as a video uint8 [1, T, 3, H, W] to the TorchRL logger
    # (log_video "eval/rollout" at step = episode); off: drawing it makes the Quick start's evaluation about
    # 3x as long, and logger=csv stores 28 MiB per evaluation (python -m benchmarks.eval_video_cost)
    log_video: bool = False
    # Trainer callbacks, dotted paths of classes instantiated without arguments (my_pkg.MyCallback), in order
    # (torchrl_damac/train/callbacks.py: the hooks and the metrics a callback adds to train.csv / eval.csv)
    callbacks: List[str] = field(default_factory=list)
    heatmap_episodes: int = 8  # evaluation episodes whose positions make one heatmap
    # figures written at the end: all (reward_curve.png, heatmaps.png, rollout.gif) | rollout (the GIF
    # only: tiny sweeps whose figures are drawn across runs) | none; the CSVs and trajectories are
    # always written
    figures: str = "all"
    progress: bool = True  # tqdm progress bar
    threads: int = 1  # torch intra-op threads
    # seeds side by side in one process: seed, seed+1, ..., seed+num_seeds-1 as independent replicas, each
    # writing <run_dir>/seed<k>/ (off-policy DAMAC; train/replicas.py says what the replicas share: nothing)
    num_seeds: int = 1


@dataclass
class LoggerConfig:
    """A TorchRL logger besides the always-written metrics CSV files."""

    backend: str = "csv"  # csv | wandb | tensorboard | mlflow | none (tensorboard, mlflow: optional extras)
    project: str = "torchrl_damac"
    offline: bool = True  # wandb without network


@dataclass
class RunConfig:
    env: EnvConfig = field(default_factory=EnvConfig)
    algo: AlgoConfig = field(default_factory=DamacConfig)  # the algorithm's config class, by algo.name
    train: TrainConfig = field(default_factory=TrainConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)
    seed: int = 0
    device: str = "cpu"
    resume: Optional[str] = None  # a run directory or checkpoint file to continue

    def validate(self) -> "RunConfig":
        """Raise ``ValueError`` naming the first bad value and what is allowed."""
        def bad(key, value, allowed):
            raise ValueError(f"config {key}={value!r} is not allowed: {allowed}")

        e, a, t, lg = self.env, self.algo, self.train, self.logger
        if e.name not in (CUSTOM, VMAS) and e.name not in SCENARIOS:
            bad("env.name", e.name, f"known scenarios are {sorted(SCENARIOS)} (the maps in {MAPS_DIR}), "
                f"{CUSTOM} with env.map_file=PATH (a map file of your own), or {VMAS} with "
                "env.scenario=NAME (a VMAS scenario)")
        vmas_keys = {"env.scenario": e.scenario, "env.scenario_kwargs": dict(e.scenario_kwargs),
                     "env.ignore_scenario_done": e.ignore_scenario_done}
        given = [(key, value) for key, value in vmas_keys.items() if value not in (None, {}, False)]
        if e.name != VMAS and given:
            bad(*given[0], f"only read with env.name={VMAS} (a VMAS scenario), and env.name={e.name} is "
                "one of ours; give env=vmas env.scenario=NAME, or leave it out")
        if e.name == VMAS:
            self._validate_vmas(bad)
        elif e.name != CUSTOM and e.map_file is not None:
            bad("env.map_file", e.map_file, f"only read with env.name={CUSTOM}, and env.name={e.name} is a "
                f"map of the package; give one map: env={e.name} or env.map_file={e.map_file} (alone)")
        if e.agent_radius is not None and not e.agent_radius > 0:
            bad("env.agent_radius", e.agent_radius, "must be > 0 or null")
        if e.num_envs < 1:
            bad("env.num_envs", e.num_envs, "must be >= 1")
        if e.cell_size is not None and not (math.isfinite(e.cell_size) and e.cell_size > 0):
            bad("env.cell_size", e.cell_size,
                "must be a finite number > 0 (the side of one map character, world units) or null")
        if e.max_steps is not None and e.max_steps < 1:
            bad("env.max_steps", e.max_steps, "must be >= 1 or null")
        if e.integrator not in ("velocity_first", "position_first"):
            bad("env.integrator", e.integrator, "velocity_first or position_first")
        if e.lambda_connectivity not in (4, 8):
            bad("env.lambda_connectivity", e.lambda_connectivity, "4 or 8")
        if not 0 <= e.lambda_floor < 1:
            bad("env.lambda_floor", e.lambda_floor, "must be in [0, 1) (0.5 is Algorithm 2)")
        if a.name not in ALGORITHMS:
            bad("algo.name", a.name, f"known algorithms are {list(ALGORITHMS)}")
        if not isinstance(a, config_class(a.name)):
            bad("algo", type(a).__name__, f"algo.name={a.name} needs a {config_class(a.name).__name__}")
        a.validate()
        if t.episodes <= 0:
            bad("train.episodes", t.episodes, "must be > 0")
        if t.batch_size < 1:
            bad("train.batch_size", t.batch_size, "must be >= 1")
        if t.batch_size > t.buffer_size:
            bad("train.batch_size", t.batch_size, f"must not exceed train.buffer_size={t.buffer_size}")
        for key in ("steps_per_update", "updates_per_cycle", "eval_episodes", "threads", "num_seeds"):
            if getattr(t, key) < 1:
                bad(f"train.{key}", getattr(t, key), "must be >= 1")
        refusal = ALGORITHMS[a.name].replicas_refusal(t.num_seeds)  # the algorithm's rule, in config keys
        if refusal:
            supported = [name for name, c in ALGORITHMS.items() if c.supports_replicas]
            bad("train.num_seeds", t.num_seeds, f"seeds side by side are supported for algo.name in "
                f"{supported}, not {a.name!r} ({refusal}): run one process per seed (train.num_seeds=1)")
        if t.num_seeds > 1 and getattr(a, "share_params", False):
            bad("algo.share_params", True, f"with train.num_seeds={t.num_seeds}: seeds side by side need "
                "per-agent networks (one network for all agents has no rows to hold each seed's copy); set "
                "algo.share_params=false or train.num_seeds=1")
        if t.steps_per_batch is not None and t.steps_per_batch < 1:
            bad("train.steps_per_batch", t.steps_per_batch, "must be >= 1 or null")
        if t.figures not in FIGURES:
            bad("train.figures", t.figures, " or ".join(FIGURES))
        for key in ("eval_every", "checkpoint_every", "heatmap_episodes"):
            if getattr(t, key) < 0:
                bad(f"train.{key}", getattr(t, key), "must be >= 0")
        if t.keep_checkpoints < -1:
            bad("train.keep_checkpoints", t.keep_checkpoints, "the number of snapshots to keep: >= 0, or -1 "
                "for all")
        if t.keep_checkpoints and not t.checkpoint_every:
            bad("train.keep_checkpoints", t.keep_checkpoints, "snapshots are taken at each "
                "train.checkpoint_every, and train.checkpoint_every=0; set it to the episodes between them")
        if t.keep_best and t.num_seeds > 1:
            bad("train.keep_best", True, f"with train.num_seeds={t.num_seeds}: each seed's best evaluation "
                "comes at another episode, and a checkpoint holds all seeds at one episode; use "
                "train.keep_checkpoints (each snapshot holds every seed), or train.num_seeds=1")
        for path in t.callbacks:
            if not isinstance(path, str) or "." not in path.strip(".") or " " in path:
                bad("train.callbacks", path, "dotted paths of Callback classes, e.g. "
                    "train.callbacks=[my_pkg.MyCallback]")
        if lg.backend not in LOGGER_EXTRAS and lg.backend not in ("csv", "wandb", "none"):
            bad("logger.backend", lg.backend, "csv, wandb, tensorboard, mlflow or none")
        if t.log_video and lg.backend == "none":
            bad("train.log_video", True, "the video goes to the TorchRL logger, and logger=none has none; "
                "choose one (logger=csv, ...) or train.log_video=false")
        try:
            device = torch.device(self.device)
        except RuntimeError as err:
            raise ValueError(f"config device={self.device!r} is not a torch device: {err}") from None
        if device.type == "cuda" and (not torch.cuda.is_available()
                                      or (device.index or 0) >= torch.cuda.device_count()):
            bad("device", self.device,
                f"CUDA devices available here: {torch.cuda.device_count()}; use device=cpu")
        if device.type not in ("cpu", "cuda", "mps"):
            bad("device", self.device, "cpu, cuda[:k] or mps")
        if device.type == "mps" and not torch.backends.mps.is_available():
            bad("device", self.device, "MPS is not available here; use device=cpu")
        if e.name != VMAS:
            self._validate_scenario()
        return self

    def _validate_vmas(self, bad) -> None:
        """env=vmas: a scenario name, an episode length, none of our maps' or physics' keys (VMAS's own map
        and physics run), and batches that end with the episodes. Whether VMAS is installed and knows the
        scenario is :func:`check_runnable`'s (a finished run is read where VMAS may be missing)."""
        e = self.env
        if not isinstance(e.scenario, str) or not e.scenario:
            bad("env.scenario", e.scenario, f"env.name={VMAS} needs a VMAS scenario's name, e.g. "
                "env.scenario=give_way (or passage, multi_give_way...)")
        if e.max_steps is None:
            bad("env.max_steps", None, f"env.name={VMAS} needs an episode length (VMAS's episodes have none "
                "of their own), e.g. env.max_steps=200")
        for key, leave in OWN_SCENARIO_KEYS.items():
            if getattr(e, key) != leave:
                bad(f"env.{key}", getattr(e, key), f"not read with env.name={VMAS} (the VMAS scenario has "
                    f"its own map, agents and physics; its options go in env.scenario_kwargs); leave it at "
                    f"{leave}")
        if e.lambda_resolution is not None and not (math.isfinite(e.lambda_resolution)
                                                    and e.lambda_resolution > 0):
            bad("env.lambda_resolution", e.lambda_resolution, "must be a finite number > 0 (lambda's grid "
                "cell side, world units) or null (one agent diameter)")
        self._check_batch_length(e.max_steps)

    def _validate_scenario(self) -> None:
        """Build the scenario and its lambda field once: a bad map, area letter, unreachable goal or
        batch length fails here, before anything is written."""
        from ..domain import LambdaField
        from ..domain.grid import ResolutionError
        from .builders import build_scenario

        scenario = build_scenario(self)
        # the map's own, recorded (the key's default was 0.25 before map files had headers: runs saved
        # then compare equal on resume=auto)
        if self.env.cell_size is None:
            self.env.cell_size = scenario.cell_size
        try:  # raises on a blocked or unreachable goal, a resolution too fine or too coarse for the map
            LambdaField(scenario, self.env.lambda_resolution, self.env.lambda_connectivity,
                        floor=self.env.lambda_floor)
        except ResolutionError as err:
            value = self.env.lambda_resolution
            shown = f"null (the map's cells, {scenario.cell_size:g})" if value is None else repr(value)
            default = "" if value is None else "; or null, the map's own cells"
            raise ValueError(f"config env.lambda_resolution={shown} is not allowed: {err.allowed}{default}"
                             ) from None
        capacity = max(scenario.spawn_capacity(), 1)  # one agent alone never needs redrawing
        if self.env.separate_spawns and scenario.n_agents > capacity:
            # the start sampler would fail at the first reset, after the run directory is written
            # the scenario's agents, larger
            if self.env.n_agents is None and self.env.agent_radius is not None:
                raise ValueError(f"config env.agent_radius={self.env.agent_radius!r} is not allowed: "
                                 f"{scenario.name}'s spawn areas fit {capacity} such agents, "
                                 f"not {scenario.n_agents}")
            raise ValueError(f"config env.n_agents={scenario.n_agents} is not allowed: "
                             f"must be <= {capacity} (what {scenario.name}'s spawn areas fit)")
        self._check_batch_length(scenario.max_steps)

    def _check_batch_length(self, max_steps: int) -> None:
        """``train.steps_per_batch`` must divide the episode length, so that episodes end on batch ends."""
        steps = self.train.steps_per_batch
        if steps is not None and max_steps % steps:
            divisors = [d for d in range(1, min(max_steps, 50) + 1) if max_steps % d == 0]
            raise ValueError(
                f"config train.steps_per_batch={steps} is not allowed: it must divide the episode length "
                f"{max_steps} (so that episodes end on batch ends); divisors are {divisors}, "
                "or null for the largest up to 10"
            )

    def steps_per_batch(self, max_steps: int) -> int:
        """``train.steps_per_batch``, or the largest divisor of ``max_steps`` up to 10 when it is null."""
        if self.train.steps_per_batch is not None:
            return self.train.steps_per_batch
        return max(d for d in range(1, min(max_steps, 10) + 1) if max_steps % d == 0)


def check_runnable(cfg: RunConfig) -> None:
    """What a run needs from this machine beyond valid values, checked before anything is written (and not
    by :meth:`RunConfig.validate`, which also runs where a finished run is only read): the package of
    ``logger.backend`` and the classes ``train.callbacks`` names. ``ValueError`` in one line otherwise."""
    backend = cfg.logger.backend
    if backend in LOGGER_EXTRAS:
        module, extra = LOGGER_EXTRAS[backend]
        if not _installed(module):
            raise ValueError(f"config logger.backend={backend!r} needs the {module} package, which is not "
                             f'installed: pip install "torchrl_damac[{extra}]" (or logger=csv)')
    needs = VIDEO_NEEDS.get(backend)
    if cfg.train.log_video and needs and not _installed(needs):
        raise ValueError(f"config train.log_video=true with logger.backend={backend!r} needs the {needs} "
                         f"package (TorchRL's {backend} logger encodes the video with it), which is not "
                         f"installed: pip install {needs}, or logger=csv")
    if cfg.env.name == VMAS:  # VMAS installed, and the scenario one of its own
        from ..integrations.vmas import INSTALL_HINT

        if not _installed("vmas"):
            raise ValueError(f"config env.name={VMAS!r} needs the vmas package, which is not installed: "
                             f"{INSTALL_HINT}")
        from torchrl.envs.libs.vmas import VmasEnv

        known = sorted(VmasEnv.available_envs)
        if cfg.env.scenario not in known:
            raise ValueError(f"config env.scenario={cfg.env.scenario!r} is not allowed: VMAS's scenarios are "
                             f"{known}")
    from .callbacks import resolve_callback

    for path in cfg.train.callbacks:
        resolve_callback(path)


def _installed(module: str) -> bool:
    import importlib.util
    import sys

    if module in sys.modules:  # imported already, or set to None: an import that fails
        return sys.modules[module] is not None
    return importlib.util.find_spec(module) is not None


def run_schema(algo_name: str = "damac"):
    """The structured (typed) OmegaConf schema of a run whose algorithm is ``algo_name``."""
    from omegaconf import OmegaConf

    return OmegaConf.structured(RunConfig(algo=config_class(algo_name)()))


def run_dir_env(name: str, scenario: Optional[str] = None, map_file: Optional[str] = None) -> str:
    """The env part of a run's directory (``hydra.run.dir``, ``hydra.sweep.subdir``, resolver
    ``damac_env_dir``): the map's name (``bottleneck``), with the VMAS scenario (``vmas_give_way``) or the
    map file's stem (``custom_two_doors``) where ``env.name`` alone does not say which, so that a sweep over
    scenarios or map files writes each into a directory of its own."""
    if scenario:
        return f"{name}_{scenario}"
    if map_file:
        return f"{name}_{Path(str(map_file)).stem}"
    return name


def register_configs() -> None:
    """Store the schemas in Hydra's ConfigStore, an ``env`` entry per map of the maps folder
    (``env=<stem>``, read from the folder at each call: a new map is one file) and a ``method`` entry per
    algorithm (``method=maac``: the algorithm at its defaults), and register the ``damac_env_dir``
    resolver of the run directories (:func:`run_dir_env`); the app calls it before composing."""
    from hydra.core.config_store import ConfigStore
    from omegaconf import OmegaConf

    OmegaConf.register_new_resolver("damac_env_dir", run_dir_env, replace=True)
    cs = ConfigStore.instance()
    # the group default merges any algorithm config over the base class (its fields are those of algo.name)
    cs.store(name="run_schema", node=RunConfig(algo=AlgoConfig()))
    cs.store(group="env", name="env_schema", node=EnvConfig)
    for name in SCENARIOS:  # env=<stem>: every map of the maps folder, with no config file of its own
        if name != CUSTOM:
            cs.store(group="env", name=name, node=EnvConfig(name=name))
    for name, cls in ALGORITHMS.items():
        cs.store(group="algo", name=f"{name}_schema", node=cls.config_class)
        # method=<algorithm>: the algorithm at its own defaults (conf/algo/<name>.yaml), the tables' bare
        # rows; conf/method/ holds only the methods that change a setting (damac_ent, damac_quick)
        cs.store(group="method", name=name, node={"defaults": [{"override /algo": name}]}, package="_global_")
    cs.store(group="logger", name="logger_schema", node=LoggerConfig)


def to_run_config(dict_config):
    """A composed Hydra/OmegaConf config -> :class:`RunConfig` (typed, then validated)."""
    from omegaconf import OmegaConf

    cfg = OmegaConf.to_object(dict_config)
    if not isinstance(cfg, RunConfig):  # composed without the schema (a saved or a user's own config)
        algo_name = OmegaConf.select(dict_config, "algo.name", default="damac")
        cfg = OmegaConf.to_object(OmegaConf.merge(run_schema(algo_name), dict_config))
    return cfg.validate()
