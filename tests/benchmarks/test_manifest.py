"""benchmarks/manifest.py: the command it writes for a committed run composes back to that run's config."""
import shlex
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from benchmarks.manifest import _flat, manifest_rows

ROOT = Path(__file__).resolve().parents[2]
RUNS = ["custom_map", "decisive/damac_ent_tau0.005/seed2", "mappo_value/per_agent/seed1"]


@pytest.mark.parametrize("run", RUNS)
def test_the_command_composes_back_to_the_runs_config(run, monkeypatch):
    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    from torchrl_damac.train.config import register_configs

    path = ROOT / "benchmarks" / "results" / run
    if not (path / "config.yaml").exists():
        pytest.skip(f"{run} is not committed")
    monkeypatch.chdir(ROOT)  # map files are named relative to the repository root
    [row] = manifest_rows(path)
    words = shlex.split(row["command"])
    assert words[0] == "damac-train"
    register_configs()
    GlobalHydra.instance().clear()
    with initialize_config_module(config_module="torchrl_damac.conf", version_base="1.3"):
        composed = _flat(OmegaConf.to_container(compose(config_name="config", overrides=words[1:])))
    saved = _flat(OmegaConf.to_container(OmegaConf.load(path / "config.yaml")))
    saved.pop("resume", None)
    assert {k: composed.get(k) for k in saved} == saved
