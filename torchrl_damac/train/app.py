"""The Hydra app: ``damac-train`` / ``python -m torchrl_damac.train``.

Hydra composes ``conf/`` (shipped inside the package as ``torchrl_damac.conf``), this module turns the
result into a :class:`RunConfig`, validates it, builds a TorchRL logger and hands both to the plain
Python :class:`Trainer`. Examples::

    damac-train                                    # the Quick start: method=damac_quick (DAMAC that learns)
    damac-train method=damac experiment=paper      # the paper's DAMAC and budget
    damac-train env=crossing_corridor experiment=paper seed=3
    damac-train algo.beta=0 train.episodes=200 logger=wandb
    damac-train algo=maac algo.beta=1                 # a baseline: maac | coma | maddpg | mappo (+ lambda)
    damac-train -m seed=0,1,2 algo.beta=0,1        # a sweep (hydra/launcher=submitit_slurm_cpu on SLURM)
    damac-train resume=outputs/bottleneck/damac_beta1.0/seed0/<date>
    damac-train -m method=damac,maac env=bottleneck,crossing_corridor seed=0,1 resume=auto \
        hydra.sweep.dir=sweeps/main     # a restartable sweep: finished runs are skipped, others resume

``method=`` picks a row of the paper's tables (an algorithm and its settings, ``conf/method/``);
``resume=auto`` continues the run in the run's own directory when it holds a checkpoint (and skips it
when it is finished), so that the same sweep command can be run again after an interruption.
"""
from __future__ import annotations

import json
import sys
import typing
from pathlib import Path

from .checkpoints import FINISHED_MARKER

__all__ = ["main", "resumed_config", "run", "CONFIG_GROUPS"]

#: the config groups of ``conf/``; a resumed run cannot switch them
CONFIG_GROUPS = ("env", "algo", "logger", "experiment", "method")

#: ``resume=auto``: continue in this run's own directory if it holds a checkpoint, else start there
AUTO_RESUME = "auto"


def __getattr__(name: str):
    """``to_run_config`` lives in :mod:`.config` (typed configs pull in torch): imported when first asked
    for, so the app's early errors stay quick."""
    if name == "to_run_config":
        from .config import to_run_config

        return to_run_config
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _to_run_config(dict_config):
    from .config import to_run_config

    return to_run_config(dict_config)


def make_logger(cfg, run_dir: Path):
    """The TorchRL logger the config asks for (``None`` for ``logger=none``)."""
    from torchrl.record.loggers import CSVLogger, WandbLogger

    name = logger_name(cfg, run_dir)
    if cfg.logger.backend == "csv":
        return CSVLogger(exp_name=name, log_dir=str(run_dir / "torchrl_logs"))
    if cfg.logger.backend == "wandb":
        id_file = run_dir / "wandb_id.txt"  # one wandb run per run directory, continued on resume
        if not id_file.exists():
            import uuid

            id_file.write_text(uuid.uuid4().hex[:12])
        return WandbLogger(exp_name=name, offline=cfg.logger.offline, save_dir=str(run_dir),
                           project=cfg.logger.project, id=id_file.read_text().strip())
    return None


def logger_name(cfg, run_dir: Path) -> str:
    """The logger's experiment name: the one the run directory's ``torchrl_logs/`` already holds, if it holds
    one (a resumed or restarted run continues its own experiment), else one from the run's settings."""
    logs = Path(run_dir) / "torchrl_logs"
    existing = [p.name for p in logs.iterdir() if p.is_dir()] if logs.is_dir() else []
    if len(existing) == 1:
        return existing[0]
    return f"{cfg.algo.name}_{cfg.env.name}_beta{cfg.algo.beta}_seed{cfg.seed}"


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


#: :func:`resume_status`: the checkpoint holds all the episodes, the end-of-run files are missing
COMPLETE = "complete"

#: what a checkpoint's config must share with the run that continues it (an other run's checkpoint.pt
#: copied into a run directory is refused naming the first that differs)
_CHECKPOINT_IDENTITY = ("algo.name", "env.name", "env.num_envs", "env.n_agents", "train.num_seeds", "seed")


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
    run_dir = resume if resume.is_dir() else resume.parent
    path = resume / "checkpoint.pt" if resume.is_dir() else resume
    marker = run_dir / FINISHED_MARKER
    done = json.loads(marker.read_text())["episodes"] if marker.exists() else None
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
    """For a resume of a finished run (``finished.json`` covers ``train.episodes``): what to do instead."""
    status = resume_status(cfg)
    return status if status not in (None, COMPLETE) else None


def run(cfg, run_dir) -> dict:
    """Train from a :class:`RunConfig` into ``run_dir`` (resuming if ``cfg.resume`` is set)."""
    import dataclasses

    from omegaconf import OmegaConf

    from .loop import Trainer

    run_dir = Path(run_dir)
    status = resume_status(cfg)
    if cfg.resume:
        resumed = Path(cfg.resume)
        run_dir = resumed if resumed.is_dir() else resumed.parent
        if status not in (None, COMPLETE):
            print(f"damac-train: {status}", file=sys.stderr)
            return {}
    if status == COMPLETE:  # killed after its last checkpoint: write what the end of the run writes
        trainer = Trainer(dataclasses.replace(cfg, resume=None), run_dir)
        trainer.load_checkpoint(cfg.resume)
        print(f"damac-train: {run_dir} holds all {trainer.counters['episodes']} episodes but not its "
              "end-of-run files: writing them", file=sys.stderr)
        trainer.finish()
        return {}
    run_dir.mkdir(parents=True, exist_ok=True)
    OmegaConf.save(OmegaConf.structured(cfg),
                   run_dir / ("config_resumed.yaml" if cfg.resume else "config.yaml"))
    if cfg.train.num_seeds == 1:
        logger = make_logger(cfg, run_dir)
        loggers = [logger]
    else:  # one logger per replica, in its seed<k>/ directory
        from .replicas import replica_seeds

        seeds = replica_seeds(cfg.seed, cfg.train.num_seeds)
        loggers = [make_logger(dataclasses.replace(cfg, seed=k), run_dir / f"seed{k}") for k in seeds]
        logger = None if all(lg is None for lg in loggers) else loggers
    trainer = Trainer(dataclasses.replace(cfg, resume=None), run_dir, logger=logger)
    d = trainer.algorithm.describe()
    print(f"{d['algorithm']} ({d['learns']}, {d['loss']}, networks {d['networks']}; lambda: {d['lambda']}, "
          f"beta={d['beta']}; {with_values(d['schedule'], cfg)})")
    if cfg.resume:
        trainer.load_checkpoint(cfg.resume)
    try:
        result = trainer.train()
    finally:
        if cfg.logger.backend == "wandb":
            for lg in loggers:
                if lg is not None:
                    lg.experiment.finish()
    where = "" if cfg.train.num_seeds == 1 else (
        f" (one seed<k>/ per seed; checkpoint.pt of all {cfg.train.num_seeds} here)")
    figures = {"all": "   curve: reward_curve.png   heatmaps: heatmaps.png   rollout.gif",
               "rollout": "   rollout.gif", "none": ""}[cfg.train.figures]
    print(f"run directory: {run_dir.resolve()}{where}\n"
          f"  metrics: train.csv, eval.csv{figures}   checkpoint: checkpoint.pt")
    return result


def with_values(text: str, cfg) -> str:
    """``text`` with every config key it names (``train.updates_per_cycle``, ``env.num_envs``...) replaced
    by the key's value in ``cfg``: the banner prints what the run does, not where to set it."""
    import re

    def value(match):
        node = cfg
        for part in match.group(0).split("."):
            if not hasattr(node, part):
                return match.group(0)
            node = getattr(node, part)
        return str(node)

    return re.sub(r"\b(?:train|env|algo|logger)\.[A-Za-z_]+\b", value, text)


def resumed_config(resume: str, overrides=()):
    """The config of the run at ``resume`` (its ``config.yaml``) with explicit ``key=value`` overrides on top.

    A resumed run keeps its own settings: only what the command line names changes (for example
    ``train.episodes=800`` to extend it).
    """
    from omegaconf import OmegaConf

    path = Path(resume)
    if not path.exists():
        raise ValueError(f"resume={resume!r}: no such run directory or checkpoint file")
    run_dir = path if path.is_dir() else path.parent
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


#: what defines a run (its directory's name: env, algorithm, beta, seed) or the shapes its checkpoint holds:
#: a resume keeps them (``env.*`` is the task, all of it but the speed option ``env.compile_step``)
_FIXED_ON_RESUME = ("seed", "algo.name", "algo.beta", "algo.hidden", "algo.depth", "algo.share_params",
                    "train.num_seeds", "train.buffer_size")


def _fixed_on_resume(key: str) -> bool:
    return key in _FIXED_ON_RESUME or (key.startswith("env.") and key != "env.compile_step")


def to_run_config_without_resume(dict_config):
    """:func:`~torchrl_damac.train.config.to_run_config` of a composed config whose ``resume`` is ``auto``."""
    from omegaconf import OmegaConf

    dict_config = OmegaConf.merge(dict_config, {"resume": None})
    return _to_run_config(dict_config)


#: settings a run may change when it continues (``resume=auto`` compares everything else)
_CONTINUABLE = ("resume", "train.episodes", "train.progress")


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


def _hydra_entry(dict_config) -> None:
    from hydra.core.hydra_config import HydraConfig
    from omegaconf.errors import OmegaConfBaseException

    hydra_cfg = HydraConfig.get()
    output_dir = Path(hydra_cfg.runtime.output_dir)
    try:
        if dict_config.get("resume") == AUTO_RESUME:
            cfg = auto_resumed_config(to_run_config_without_resume(dict_config), output_dir)
        elif dict_config.get("resume"):
            cfg = resumed_config(dict_config.resume, hydra_cfg.overrides.task)
        else:
            cfg = _to_run_config(dict_config)
        finished = finished_message(cfg)  # reads the checkpoint: a damaged or other run's one fails here
    except (ValueError, OmegaConfBaseException) as err:
        _remove_if_only_hydras(Path(hydra_cfg.runtime.output_dir), hydra_cfg.job.name)
        message = str(err).splitlines()[0] if isinstance(err, OmegaConfBaseException) else str(err)
        print(f"damac-train: {message}", file=sys.stderr)
        sys.exit(2)
    if finished:  # nothing to train: leave no new directory behind
        _remove_if_only_hydras(output_dir, hydra_cfg.job.name)
        print(f"damac-train: {finished}", file=sys.stderr)
        return
    from .loop import TrainingInterrupted

    try:
        run(cfg, output_dir)
    except TrainingInterrupted as err:  # SIGTERM (a cluster's time limit): the checkpoint is saved
        print(f"damac-train: {err}", file=sys.stderr)
        sys.exit(err.exit_code)


def _remove_if_only_hydras(output_dir: Path, job_name: str) -> None:
    """Remove the run directory Hydra made for a run that failed validation, if it holds only Hydra's
    own files (``.hydra/`` and the job log): a bad value leaves nothing behind, and nothing else is
    ever removed."""
    import shutil

    if not output_dir.is_dir():
        return
    if {p.name for p in output_dir.iterdir()} <= {".hydra", f"{job_name}.log"}:
        shutil.rmtree(output_dir)
        cwd = Path.cwd().resolve()
        for parent in output_dir.resolve().parents:  # outputs/<env>/<algo>/seed<k>/ left empty by Hydra
            if parent == cwd or cwd not in parent.parents or any(parent.iterdir()):
                break
            parent.rmdir()


#: the Hydra launchers of the ``[launchers]`` extra: the option's prefix and the plugin module it needs
_LAUNCHER_PLUGINS = {"submitit_": "hydra_plugins.hydra_submitit_launcher",
                     "ray_": "hydra_plugins.hydra_ray_launcher"}


def check_launcher(overrides) -> None:
    """Raise ``ValueError`` for ``hydra/launcher=submitit_*`` or ``ray_*`` whose Hydra plugin is not installed
    (Hydra's own message spans several lines and does not say what to install)."""
    from importlib.util import find_spec

    for override in overrides:
        key, _, value = override.lstrip("+~").partition("=")
        for prefix, module in _LAUNCHER_PLUGINS.items():
            if key != "hydra/launcher" or not value.startswith(prefix):
                continue
            try:
                installed = find_spec(module) is not None
            except ModuleNotFoundError:  # no hydra_plugins package at all
                installed = False
            if not installed:
                raise ValueError(f"hydra/launcher={value} needs the Hydra plugin {module}, which is not "
                                 'installed: pip install "torchrl_damac[launchers]"')


def check_overrides(overrides) -> None:
    """Raise ``ValueError`` for a command-line key the config does not have, or a group option that
    does not exist, naming what is allowed (Hydra's own message spans several lines)."""
    import dataclasses
    from importlib import resources

    from .config import ALGORITHMS, RunConfig, config_class

    check_launcher(overrides)
    algo_name = "damac"  # the algorithm whose algo.* keys are checked; None for a sweep over several
    for override in overrides:
        group, _, options = override.lstrip("+").partition("=")
        if group in ("algo", "method") and options:
            single = "," not in options and "(" not in options
            algo_name = ((options.strip() if group == "algo" else method_algorithm(options.strip()))
                         if single else None)
    for override in overrides:
        if override.startswith("-") or "=" not in override:
            continue
        key, value = override.split("=", 1)
        key = key.lstrip("+~")
        if key.startswith("hydra"):
            continue
        if key in CONFIG_GROUPS:
            known = sorted(f.name[:-5] for f in resources.files("torchrl_damac.conf").joinpath(key).iterdir()
                           if f.name.endswith(".yaml"))
            for option in value.split(","):
                if "(" not in option and option.strip() not in known:
                    raise ValueError(f"{key}={option.strip()} is not allowed: "
                                     f"known {key} configs are {known}")
            continue
        node = RunConfig
        for depth, part in enumerate(key.split(".")):
            fields = {f.name for f in dataclasses.fields(node)} if dataclasses.is_dataclass(node) else set()
            if part not in fields:
                where = ".".join(key.split(".")[:depth]) or "the top level"
                raise ValueError(f"config key {key} does not exist; {where} has {sorted(fields)}")
            node = typing.get_type_hints(node)[part]
            if node is typing.get_type_hints(RunConfig)["algo"]:
                if algo_name not in ALGORITHMS:
                    break  # a sweep over algorithms: each run's composition checks its own keys
                node = config_class(algo_name)  # algo.* keys are those of the chosen algorithm
        else:
            _check_scalar(key, value, node)


def method_algorithm(method: str):
    """The algorithm a ``conf/method/<method>.yaml`` selects (``None`` if there is no such method)."""
    from importlib import resources

    from omegaconf import OmegaConf

    path = resources.files("torchrl_damac.conf").joinpath("method", f"{method}.yaml")
    if not path.is_file():
        return None
    defaults = OmegaConf.to_container(OmegaConf.create(path.read_text())).get("defaults", [])
    for entry in defaults:  # the Defaults List: "- override /algo: <name>"
        if isinstance(entry, dict) and "override /algo" in entry:
            return entry["override /algo"]
    return None


def _check_scalar(key: str, value: str, annotation) -> None:
    """A command-line value for an int, float or bool key must parse as one (each option of a sweep)."""
    optional = typing.get_origin(annotation) is typing.Union and type(None) in typing.get_args(annotation)
    if optional:
        annotation = next(a for a in typing.get_args(annotation) if a is not type(None))
    if annotation not in (int, float, bool) or "(" in value or "$" in value:
        return
    for option in value.split(","):
        option = option.strip()
        if optional and option in ("null", "None"):
            continue
        try:
            if annotation is bool:
                if option.lower() not in ("true", "false"):
                    raise ValueError
            elif annotation is int:
                int(option)
            else:
                float(option)
        except ValueError:
            kind = {int: "an integer", float: "a number", bool: "true or false"}[annotation]
            raise ValueError(f"config {key}={option} is not allowed: must be {kind}"
                             + (" or null" if optional else "")) from None


#: what ``damac-train`` trains when its command line chooses no method, algorithm, experiment or resume
DEFAULT_METHOD = "damac_quick"
#: the command-line groups and keys that choose what runs; naming any of them turns the default off
_CHOOSERS = ("method", "algo", "experiment", "resume")


def with_default_method(overrides) -> tuple[list, str | None]:
    """``overrides`` with ``method=damac_quick`` added when they choose none of ``method``, ``algo``,
    ``experiment`` or ``resume``, and the line that says so (``None`` when nothing was added).

    The bare app then trains the Quick start, which reaches its goals at its budget; the paper's DAMAC is
    ``method=damac`` (with ``experiment=paper``, the paper's budget). Algorithm defaults alone
    (``algo=damac`` at the quick budget) collapse onto one action (``benchmarks/RESULTS.md``).
    """
    keys = {o.lstrip("+~").split("=", 1)[0] for o in overrides if not o.startswith("-")}
    if keys & set(_CHOOSERS) or any(o in ("-h", "--help", "--hydra-help") for o in overrides):
        return list(overrides), None
    message = (f"damac-train: no method= given, so the Quick start: method={DEFAULT_METHOD} (DAMAC with an "
               "entropy bonus of 0.01, beta 2, lambda floor 0, 1600 episodes; conf/method/damac_quick.yaml). "
               "The paper's DAMAC: damac-train method=damac experiment=paper")
    # beside the other overrides (Hydra reads them as one run of positional arguments, flags before or after)
    at = next((k for k, o in enumerate(overrides) if "=" in o and not o.startswith("-")), len(overrides))
    return [*overrides[:at], f"method={DEFAULT_METHOD}", *overrides[at:]], message


def main() -> None:
    """Console entry point."""
    import hydra

    from .config import register_configs

    sys.argv[1:], message = with_default_method(sys.argv[1:])
    if message:
        print(message, flush=True)
    try:
        check_overrides(sys.argv[1:])
    except ValueError as err:
        print(f"damac-train: {err}", file=sys.stderr)
        sys.exit(2)
    register_configs()
    hydra.main(version_base="1.3", config_path="pkg://torchrl_damac.conf",
               config_name="config")(_hydra_entry)()


if __name__ == "__main__":
    main()
