"""The manifest of the committed runs: for every run directory under ``benchmarks/results``, the command
that reproduces it, its seed and budget, and the commit and machine it was made on where those were
recorded.

    python -m benchmarks.manifest [--results benchmarks/results] [--out benchmarks/results/manifest.csv]

The command is ``damac-train`` with every setting in which the run's ``config.yaml`` differs from the app's
defaults for its map and algorithm (so it reproduces the run's configuration exactly, whatever presets the
original command used). The commit and machine come from ``finished.json``'s ``provenance`` (runs made since
it was recorded), else from the ``commands.txt`` of the run's result set (the sweep scripts write the commit
there), else they read ``not recorded``.
"""
from __future__ import annotations

import argparse
import csv
import json
import re
from pathlib import Path

NOT_RECORDED = "not recorded"
COLUMNS = ("run", "method", "scenario", "seed", "episodes", "command", "commit", "machine")


def _flat(tree, prefix: str = "") -> dict:
    if not isinstance(tree, dict):
        return {prefix: tree}
    flat = {}
    for key, value in tree.items():
        flat.update(_flat(value, f"{prefix}{key}.") if isinstance(value, dict) else {f"{prefix}{key}": value})
    return flat


def _format(value) -> str:
    """A value as a Hydra override writes it."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(_format(v) for v in value) + "]"
    text = str(value)
    return f"'{text}'" if re.search(r"[\s,=\[\]{}()'\"]", text) else text


def _defaults(env_group: str, algo: str) -> dict:
    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra
    from omegaconf import OmegaConf

    from torchrl_damac.train.config import register_configs

    register_configs()
    GlobalHydra.instance().clear()
    with initialize_config_module(config_module="torchrl_damac.conf", version_base="1.3"):
        cfg = compose(config_name="config", overrides=[f"env={env_group}", f"algo={algo}"])
    return _flat(OmegaConf.to_container(cfg, resolve=False))


def run_command(config: dict, defaults_of) -> str:
    """``damac-train`` with the settings of ``config`` (a run's saved config) that differ from the defaults
    (``defaults_of(env group, algorithm) -> flat dict``)."""
    env = config["env"]["name"]
    env_group = env if env in ("bottleneck", "crossing_corridor", "open_room", "vmas") else "custom"
    algo = config["algo"]["name"]
    defaults = defaults_of(env_group, algo)
    overrides = [f"env={env_group}", f"algo={algo}"]
    for key, value in sorted(_flat(config).items()):
        if key in ("resume",) or key.startswith("hydra"):
            continue
        if key not in defaults or defaults[key] != value:
            overrides.append(f"{key}={_format(value)}")
    return "damac-train " + " ".join(overrides)


def _recorded(run: Path, results: Path) -> tuple[str, str]:
    marker = run / "finished.json"
    if marker.exists():
        record = json.loads(marker.read_text()).get("provenance")
        if record:
            return record.get("commit") or NOT_RECORDED, record.get("machine") or NOT_RECORDED
    parts = run.relative_to(results).parts
    for depth in range(len(parts) - 1, -1, -1):  # the nearest commands.txt above the run
        commands = results.joinpath(*parts[:depth]) / "commands.txt"
        if commands.exists():
            text = commands.read_text()
            group = parts[depth]  # the sweep's name for the run's experiment (decisive_experiments.sh)
            done = re.findall(rf"{re.escape(group)}: done in \d+ s \(commit (\w+)\)", text)
            anywhere = re.findall(r"commit (\w{7,40})", text)
            commit = done[-1] if done else (anywhere[0] if anywhere else NOT_RECORDED)
            return commit, NOT_RECORDED
    return NOT_RECORDED, NOT_RECORDED


def manifest_rows(results: Path) -> list[dict]:
    """One row per run directory (``config.yaml`` and ``eval.csv``) under ``results``."""
    from functools import lru_cache

    from omegaconf import OmegaConf

    from torchrl_damac.analysis.runs import read_run

    defaults_of = lru_cache(maxsize=None)(_defaults)
    rows = []
    for eval_csv in sorted(results.rglob("eval.csv")):
        run = eval_csv.parent
        if not (run / "config.yaml").exists():
            continue
        config = OmegaConf.to_container(OmegaConf.load(run / "config.yaml"))
        info = read_run(run)
        commit, machine = _recorded(run, results)
        rows.append({"run": run.relative_to(results).as_posix(), "method": info.method,
                     "scenario": info.scenario, "seed": info.seed,
                     "episodes": int(info.episodes[-1]) if len(info.episodes) else 0,
                     "command": run_command(config, defaults_of), "commit": commit, "machine": machine})
    return rows


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description="The manifest of the committed runs (run -> command, "
                                                 "commit, seed, machine).")
    parser.add_argument("--results", type=Path, default=Path("benchmarks/results"))
    parser.add_argument("--out", type=Path, default=None, help="default: RESULTS/manifest.csv")
    args = parser.parse_args(argv)
    out = args.out or args.results / "manifest.csv"
    rows = manifest_rows(args.results)
    with out.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    recorded = sum(r["commit"] != NOT_RECORDED for r in rows)
    print(f"manifest: {len(rows)} runs, {recorded} with their commit, into {out}")


if __name__ == "__main__":
    main()
