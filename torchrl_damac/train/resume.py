"""What a resumed run is: its config and its checkpoint.

``resume=<dir>`` continues the run in ``<dir>`` with the settings its ``config.yaml`` saved, changed only
where the command line names a key (:func:`resumed_config`); ``resume=auto`` continues the run in the
run's own directory if that holds one with the same settings, or starts it there
(:func:`auto_resumed_config`). :func:`resume_status` then says, reading the checkpoint without loading it,
whether there is anything left to train. Everything here reads; nothing trains.

``resume=<run>/checkpoints/episode_<N>.pt`` (a snapshot, :mod:`.checkpoints`) continues that run's state at
episode N into the run directory of this invocation, never into ``<run>`` itself, whose later episodes it
would overwrite (:func:`snapshot_target_refusal`).
"""
from __future__ import annotations

import json
from pathlib import Path

from .checkpoints import FINISHED_MARKER, is_snapshot, run_dir_of
from .overrides import CONFIG_GROUPS

__all__ = ["AUTO_RESUME", "COMPLETE", "auto_resumed_config", "checkpoint_episodes", "finished_message",
           "resume_status", "resumed_config", "snapshot_target_refusal", "to_run_config_without_resume"]

#: ``resume=auto``: continue in this run's own directory if it holds a checkpoint, else start there
AUTO_RESUME = "auto"

#: :func:`resume_status`: the checkpoint holds all the episodes, the end-of-run files are missing
COMPLETE = "complete"

#: what a checkpoint's config must share with the run that continues it (an other run's checkpoint.pt
#: copied into a run directory is refused naming the first that differs)
_CHECKPOINT_IDENTITY = ("algo.name", "env.name", "env.num_envs", "env.n_agents", "train.num_seeds", "seed")

#: what defines a run (its directory's name: env, algorithm, beta, seed) or the shapes its checkpoint holds:
#: a resume keeps them (``env.*`` is the task, all of it but the speed option ``env.compile_step``)
_FIXED_ON_RESUME = ("seed", "algo.name", "algo.beta", "algo.hidden", "algo.depth", "algo.share_params",
                    "train.num_seeds", "train.buffer_size")

#: settings a run may change when it continues (``resume=auto`` compares everything else)
_CONTINUABLE = ("resume", "train.episodes", "train.progress", "train.keep_checkpoints", "train.keep_best",
                "train.log_video", "train.callbacks")


def _to_run_config(dict_config):
    from .config import to_run_config  # typed configs pull in torch: imported when first needed

    return to_run_config(dict_config)


def checkpoint_episodes(resume) -> int:
    """Episodes the checkpoint at ``resume`` (a run directory or the file) has trained, read lazily."""
    import torch

    path = Path(resume)
    path = path / "checkpoint.pt" if path.is_dir() else path
    marker = path.parent / FINISHED_MARKER
    # a finished run kept without its checkpoint (a committed sweep)
    if not path.exists() and marker.exists():
        return int(json.loads(marker.read_text())["episodes"])
    if not path.exists():
        raise ValueError(f"resume={str(resume)!r}: no checkpoint.pt there yet; the run has not reached its "
                         "first checkpoint (train.checkpoint_every), start it again instead")
    state = torch.load(path, mmap=True, weights_only=False, map_location="cpu")
    return int(state["counters"]["episodes"])


def resume_status(cfg):
    """What a resume has to do: ``None`` (train on), :data:`COMPLETE` (the checkpoint holds all
    ``train.episodes`` but the run has no ``finished.json``: write the end-of-run files) or the message that
    the run is finished. Reads only; raises ``ValueError`` (one line) for a missing, empty, damaged or other
    run's checkpoint."""
    import dataclasses

    from .checkpoints import inspect_checkpoint

    if not cfg.resume:
        return None
    resume = Path(cfg.resume)
    run_dir = run_dir_of(resume)
    path = resume / "checkpoint.pt" if resume.is_dir() else resume
    marker = run_dir / FINISHED_MARKER
    # a snapshot starts a new run directory: the source run being finished does not matter
    done = json.loads(marker.read_text())["episodes"] if marker.exists() and not is_snapshot(path) else None
    if done is not None and done >= cfg.train.episodes:
        return (f"the run at {run_dir} is finished ({done} episodes, train.episodes={cfg.train.episodes}); "
                f"to train it further: damac-train resume={run_dir} train.episodes={2 * done}")
    if not path.exists() and done is not None:
        raise ValueError(f"resume={cfg.resume!r}: a finished run of {done} episodes kept without its "
                         f"checkpoint.pt, so it cannot be trained on to train.episodes={cfg.train.episodes}")
    if not path.exists():
        checkpoint_episodes(cfg.resume)  # raises, saying why
    state = inspect_checkpoint(path, cfg.resume)
    absent = object()
    for key in _CHECKPOINT_IDENTITY:
        theirs, ours = _lookup(state["config"], key, absent), _lookup(dataclasses.asdict(cfg), key)
        if theirs is not absent and theirs != ours:  # absent: a checkpoint older than the setting
            raise ValueError(f"resume={cfg.resume!r}: {path.name} holds {key}={theirs!r}, "
                             f"not this run's {ours!r}")
    return COMPLETE if int(state["counters"]["episodes"]) >= cfg.train.episodes else None


def finished_message(cfg):
    """For a resume of a finished run (``finished.json`` covers ``train.episodes``): what to do instead.

    The app's last check before a run starts, so it also raises ``ValueError`` (one line) for what the run
    needs from this machine (:func:`~torchrl_damac.train.config.check_runnable`: the logger's package, the
    callbacks' classes)."""
    from .config import check_runnable

    check_runnable(cfg)
    refusal = snapshot_target_refusal(cfg.resume, _app_run_dir())
    if refusal:
        raise ValueError(refusal)
    status = resume_status(cfg)
    return status if status not in (None, COMPLETE) else None


def resumed_config(resume: str, overrides=()):
    """The config of the run at ``resume`` (its ``config.yaml``) with explicit ``key=value`` overrides on top.

    A resumed run keeps its own settings: only what the command line names changes (for example
    ``train.episodes=800`` to extend it).
    """
    from omegaconf import OmegaConf

    path = Path(resume)
    if not path.exists():
        raise ValueError(f"resume={resume!r}: no such run directory or checkpoint file")
    run_dir = run_dir_of(path)
    saved = run_dir / "config.yaml"
    if not saved.exists():
        raise ValueError(f"resume={resume!r}: {run_dir} holds no config.yaml, so it is not a run "
                         "directory of damac-train")
    for override in overrides:
        key = override.lstrip("+~").split("=", 1)[0]
        if key in CONFIG_GROUPS:
            raise ValueError(
                f"resume={resume!r}: {override!r} selects another {key} config; a resumed run keeps its "
                f"configuration (single keys may change, e.g. train.episodes=...); start a new run instead"
            )
    cfg = OmegaConf.load(saved)
    extra = [o.lstrip("+") for o in overrides if not o.startswith(("resume=", "hydra.", "hydra/"))]
    before = OmegaConf.to_container(_with_schema_defaults(cfg))
    cfg = OmegaConf.merge(cfg, OmegaConf.from_dotlist(extra))
    after = OmegaConf.to_container(_with_schema_defaults(cfg))
    for override in extra:
        key = override.split("=", 1)[0]
        if _fixed_on_resume(key) and _lookup(after, key) != _lookup(before, key):
            raise ValueError(f"config {key}={_lookup(after, key)!r} is not allowed on resume: the run has "
                             f"{_lookup(before, key)!r}")
    cfg.resume = str(resume)
    return _to_run_config(cfg)


def snapshot_target_refusal(resume, run_dir):
    """Why ``resume`` (a snapshot) may not continue into ``run_dir``, or ``None``: a snapshot continues into a
    new run directory, and ``run_dir`` is the run it was taken from."""
    if not resume or run_dir is None or not is_snapshot(resume) \
            or Path(run_dir).resolve() != run_dir_of(resume).resolve():
        return None
    source = run_dir_of(resume)
    return (f"resume={str(resume)!r}: a snapshot continues into a new run directory, and "
            f"hydra.run.dir={str(run_dir)!r} is the run it was taken from (its later episodes would be "
            f"lost); leave hydra.run.dir out or name a new one, or resume={source} to continue its latest "
            "checkpoint.pt")


def _app_run_dir():
    """The run directory Hydra made for this invocation of the app, or ``None`` outside the app."""
    from hydra.core.hydra_config import HydraConfig

    return Path(HydraConfig.get().runtime.output_dir) if HydraConfig.initialized() else None


def _fixed_on_resume(key: str) -> bool:
    return key in _FIXED_ON_RESUME or (key.startswith("env.") and key != "env.compile_step")


def to_run_config_without_resume(dict_config):
    """:func:`~torchrl_damac.train.config.to_run_config` of a composed config whose ``resume`` is ``auto``."""
    from omegaconf import OmegaConf

    dict_config = OmegaConf.merge(dict_config, {"resume": None})
    return _to_run_config(dict_config)


def auto_resumed_config(cfg, run_dir: Path):
    """``resume=auto``: ``cfg`` continuing the run in ``run_dir`` if that holds a checkpoint, else ``cfg``
    as a fresh run there (rows a run killed before its first checkpoint left in the tables are dropped:
    the fresh run writes them again).

    Raises ``ValueError`` if ``run_dir`` holds a run with other settings than ``cfg`` (apart from
    ``train.episodes``): a sweep directory reused for another experiment is never continued silently.
    """
    import dataclasses

    from omegaconf import OmegaConf

    from .tables import CsvTable, clear_logger_files

    run_dir = Path(run_dir)
    has_checkpoint = (run_dir / "checkpoint.pt").exists()
    marker = run_dir / FINISHED_MARKER
    if not has_checkpoint and not marker.exists():
        from .replicas import replica_seeds

        replica_dirs = [run_dir / f"seed{k}" for k in replica_seeds(cfg.seed, cfg.train.num_seeds)]
        for directory in replica_dirs if cfg.train.num_seeds > 1 else []:
            if (directory / ".hydra").exists() or (directory / "checkpoint.pt").exists():
                raise ValueError(f"resume=auto: {directory} holds a run of its own (one process per seed), "
                                 f"where train.num_seeds={cfg.train.num_seeds} would write seed "
                                 f"{directory.name[4:]}; use another run directory, or one process per seed "
                                 "there (train.num_seeds=1)")
        for directory in [run_dir, *replica_dirs] if cfg.train.num_seeds > 1 else [run_dir]:
            for name in ("train.csv", "eval.csv", "eval_episodes.csv"):
                if (directory / name).exists():
                    CsvTable.clear(directory / name)
            clear_logger_files(directory)  # the logger's copies of those rows too
        return cfg
    saved = OmegaConf.to_container(_with_schema_defaults(OmegaConf.load(run_dir / "config.yaml")))
    now = OmegaConf.to_container(OmegaConf.structured(cfg))
    differences = [key for key in _flat_keys(now) | _flat_keys(saved) if key not in _CONTINUABLE
                   and _lookup(now, key) != _lookup(saved, key)]
    if differences:
        key = sorted(differences)[0]
        raise ValueError(f"resume=auto: {run_dir} holds a run with {key}={_lookup(saved, key)!r}, this "
                         f"command has {key}={_lookup(now, key)!r} ({len(differences)} setting(s) differ); "
                         "use another run directory (hydra.run.dir / hydra.sweep.dir) or resume=<dir> to "
                         "continue that run")
    if not has_checkpoint:
        done = json.loads(marker.read_text())["episodes"]
        if done < cfg.train.episodes:
            raise ValueError(f"resume=auto: {run_dir} holds a finished run of {done} episodes kept without "
                             "its checkpoint.pt, so it cannot be trained on to "
                             f"train.episodes={cfg.train.episodes}; use another run directory")
    return dataclasses.replace(cfg, resume=str(run_dir))


def _with_schema_defaults(saved_config):
    """A run's saved config with the keys today's schema added since filled in by their defaults, so a
    run written before a setting existed (e.g. ``train.num_seeds``) compares equal to a command that leaves
    the setting at its default. A saved key the schema no longer has is left as it is (it then differs)."""
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    from .config import run_schema

    try:
        return OmegaConf.merge(run_schema(OmegaConf.select(saved_config, "algo.name", default="damac")),
                               saved_config)
    except OmegaConfBaseException:
        return saved_config


def _flat_keys(tree: dict, prefix: str = "") -> set:
    keys = set()
    for k, v in tree.items():
        keys |= _flat_keys(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}"}
    return keys


def _lookup(tree: dict, dotted: str, missing=None):
    for part in dotted.split("."):
        if not isinstance(tree, dict) or part not in tree:
            return missing
        tree = tree[part]
    return tree
