"""The app's command line before Hydra reads it: what it adds and what it refuses.

``damac-train`` passes its ``key=value`` overrides through here first. Two functions complete them
(:func:`with_default_method`: the Quick start when nothing chooses what runs; :func:`with_map_file_env`:
``env.map_file=PATH`` alone means ``env=custom``), and :func:`check_overrides` refuses, in one line naming
what is allowed, a key the config does not have, a group option that does not exist, a value of the wrong
type or a launcher whose plugin is missing (Hydra's own messages span several lines). The group options
are the ones Hydra composes from: the yaml files of ``conf/`` and the entries
:func:`~torchrl_damac.train.config.register_configs` stores (one ``env`` entry per map file).
"""
from __future__ import annotations

import dataclasses
import typing
from contextlib import contextmanager

__all__ = ["CONFIG_GROUPS", "DEFAULT_METHOD", "check_launcher", "check_overrides", "group_options",
           "method_algorithm", "with_default_method", "with_map_file_env"]

#: the config groups of ``conf/``; a resumed run cannot switch them
CONFIG_GROUPS = ("env", "algo", "logger", "experiment", "method")

#: what ``damac-train`` trains when its command line chooses no method, algorithm, experiment or resume
DEFAULT_METHOD = "damac_quick"
#: the command-line groups and keys that choose what runs; naming any of them turns the default off
_CHOOSERS = ("method", "algo", "experiment", "resume")

#: the Hydra launchers of the ``[launchers]`` extra: the option's prefix and the plugin module it needs
_LAUNCHER_PLUGINS = {"submitit_": "hydra_plugins.hydra_submitit_launcher",
                     "ray_": "hydra_plugins.hydra_ray_launcher"}

#: ConfigStore entries that are schemas (``env_schema``, ``damac_schema``...), not options to choose
_SCHEMA_SUFFIX = "_schema"


@contextmanager
def _app_configs():
    """Hydra initialised on the app's configs (``conf/`` and the ConfigStore entries), and cleared on exit;
    outside a Hydra app or ``initialize`` block (the app asks before ``hydra.main``)."""
    from hydra import initialize_config_module

    from .config import register_configs

    register_configs()
    with initialize_config_module(config_module="torchrl_damac.conf", version_base="1.3"):
        yield


def group_options(group: str) -> list:
    """The options of config group ``group``, sorted: for ``env``, every map of the maps folder by its file's
    stem, and ``custom`` (the ConfigStore's ``*_schema`` entries are no options)."""
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.object_type import ObjectType

    with _app_configs():
        options = GlobalHydra.instance().config_loader().get_group_options(group, ObjectType.CONFIG)
    return sorted(o for o in options if not o.endswith(_SCHEMA_SUFFIX))


def method_algorithm(method: str):
    """The algorithm ``method=<method>`` trains (``conf/method/<method>.yaml``, or the algorithm of that
    name), read from the config Hydra composes; ``None`` if there is no such method."""
    from hydra import compose

    if method not in group_options("method"):
        return None
    with _app_configs():
        return compose(config_name="config", overrides=[f"method={method}"]).algo.name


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
            _check_group_options(key, value)
            continue
        node = RunConfig
        for depth, part in enumerate(key.split(".")):
            fields = {f.name for f in dataclasses.fields(node)} if dataclasses.is_dataclass(node) else set()
            if part not in fields:
                where = ".".join(key.split(".")[:depth]) or "the top level"
                raise ValueError(f"config key {key} does not exist; {where} has {sorted(fields)}")
            node = typing.get_type_hints(node)[part]
            if typing.get_origin(node) is dict:
                break  # a free-form mapping (env.scenario_kwargs): its keys are the scenario's own
            if node is typing.get_type_hints(RunConfig)["algo"]:
                if algo_name not in ALGORITHMS:
                    break  # a sweep over algorithms: each run's composition checks its own keys
                node = config_class(algo_name)  # algo.* keys are those of the chosen algorithm
        else:
            _check_scalar(key, value, node)


def _check_group_options(group: str, value: str) -> None:
    """Each option of ``group=value`` (a sweep's too) must be one of the group's."""
    known = group_options(group)
    for option in value.split(","):
        if "(" not in option and option.strip() not in known:
            mine = ", or a map file of your own: env.map_file=PATH" if group == "env" else ""
            raise ValueError(f"{group}={option.strip()} is not allowed: known {group} configs are "
                             f"{known}{mine}")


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


def _keys(overrides) -> dict:
    """``{key: value}`` of the ``key=value`` overrides (``+``, ``++``, ``~`` dropped; flags left out)."""
    pairs = (o.lstrip("+~").partition("=") for o in overrides if not o.startswith("-"))
    return {key: value for key, _, value in pairs}


def _beside_the_others(overrides, added: str) -> list:
    """``overrides`` with ``added`` before the first of them: Hydra reads the overrides as one run of
    positional arguments, with flags before or after."""
    at = next((k for k, o in enumerate(overrides) if "=" in o and not o.startswith("-")), len(overrides))
    return [*overrides[:at], added, *overrides[at:]]


def with_default_method(overrides) -> tuple[list, str | None]:
    """``overrides`` with ``method=damac_quick`` added when they choose none of ``method``, ``algo``,
    ``experiment`` or ``resume``, and the line that says so (``None`` when nothing was added).

    The bare app then trains the Quick start, which reaches its goals at its budget; the paper's DAMAC is
    ``method=damac`` (with ``experiment=paper``, the paper's budget). Algorithm defaults alone
    (``algo=damac`` at the quick budget) collapse onto one action (``benchmarks/RESULTS.md``).
    """
    helps = any(o in ("-h", "--help", "--hydra-help") for o in overrides)
    if set(_keys(overrides)) & set(_CHOOSERS) or helps:
        return list(overrides), None
    message = (f"damac-train: no method= given, so the Quick start: method={DEFAULT_METHOD} (DAMAC with an "
               "entropy bonus of 0.01, beta 2, lambda floor 0, 1600 episodes; conf/method/damac_quick.yaml). "
               "The paper's DAMAC: damac-train method=damac experiment=paper")
    return _beside_the_others(overrides, f"method={DEFAULT_METHOD}"), message


def with_map_file_env(overrides) -> list:
    """``overrides`` with ``env=custom`` added when they give ``env.map_file=PATH`` but choose no map
    (neither ``env=`` nor ``env.name=``): the map file is then the run's scenario, as with
    ``env=custom env.map_file=PATH``. A resume (``resume=<dir>``) keeps its run's env, so nothing is added.
    """
    from .resume import AUTO_RESUME

    keys = _keys(overrides)
    resumes_a_run = keys.get("resume", "null") not in ("null", AUTO_RESUME)
    if "env.map_file" not in keys or "env" in keys or "env.name" in keys or resumes_a_run:
        return list(overrides)
    from .config import CUSTOM

    return _beside_the_others(overrides, f"env={CUSTOM}")
