"""The Hydra app: ``damac-train`` / ``python -m torchrl_damac.train``.

The Hydra edge, and only that: :mod:`.overrides` completes and checks the command line, Hydra composes
``conf/`` (shipped inside the package as ``torchrl_damac.conf``) with the schemas and map entries of
:func:`~torchrl_damac.train.config.register_configs`, this module turns the result into a validated
:class:`RunConfig` (:mod:`.resume` when it continues a run) and hands it to :func:`.runner.run`, which
builds the TorchRL logger and the plain Python :class:`Trainer`. Examples::

    damac-train                                    # the Quick start: method=damac_quick (DAMAC that learns)
    damac-train method=damac experiment=paper      # the paper's DAMAC and budget
    damac-train env=crossing_corridor experiment=paper seed=3   # env=<stem>: any map of envs/maps/
    damac-train env.map_file=docs/maps/two_doors.txt   # a map file anywhere (env=custom is implied)
    damac-train algo.beta=0 train.episodes=200 logger=wandb
    damac-train algo=maac algo.beta=1                 # a baseline: maac | coma | maddpg | mappo (+ lambda)
    damac-train -m seed=0,1,2 algo.beta=0,1        # a sweep (hydra/launcher=submitit_slurm_cpu on SLURM)
    damac-train resume=outputs/bottleneck/damac_beta1.0/seed0/<date>
    damac-train -m method=damac,maac env=bottleneck,crossing_corridor seed=0,1 resume=auto \
        hydra.sweep.dir=sweeps/main     # a restartable sweep: finished runs are skipped, others resume

``method=`` picks a row of the paper's tables (an algorithm at its defaults, or the settings of
``conf/method/``);
``resume=auto`` continues the run in the run's own directory when it holds a checkpoint (and skips it
when it is finished), so that the same sweep command can be run again after an interruption.
"""
from __future__ import annotations

import sys
from pathlib import Path

from .checkpoints import FINISHED_MARKER
from .overrides import (CONFIG_GROUPS, DEFAULT_METHOD, check_overrides, method_algorithm, with_default_method,
                        with_map_file_env)
from .resume import (AUTO_RESUME, auto_resumed_config, finished_message, resumed_config,
                     to_run_config_without_resume)
from .runner import run

# the names above were defined here before resume.py, overrides.py and runner.py held them; kept importable
# (``to_run_config`` too, through __getattr__)
__all__ = ["CONFIG_GROUPS", "DEFAULT_METHOD", "FINISHED_MARKER", "auto_resumed_config", "check_overrides",
           "main", "method_algorithm", "resumed_config", "run", "with_default_method"]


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


def main() -> None:
    """Console entry point."""
    import hydra

    from .config import register_configs

    sys.argv[1:], message = with_default_method(with_map_file_env(sys.argv[1:]))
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
