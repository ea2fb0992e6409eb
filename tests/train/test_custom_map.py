"""`env=custom`: training on an ASCII map file from the app, and its errors."""
from __future__ import annotations

from pathlib import Path

import pytest
from test_app import compose_cfg, read_rows

from torchrl_damac.train.app import run, to_run_config

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "maps" / "two_doors.txt"
BASE = ["env=custom", f"env.map_file={EXAMPLE}", "env.routes=[[S,G]]", "env.n_agents=2", "env.max_steps=20"]
TINY = ["train.episodes=8", "train.eval_every=4", "train.checkpoint_every=4", "train.batch_size=64",
        "train.buffer_size=2000", "train.eval_episodes=2", "train.progress=false", "env.num_envs=4",
        "train.steps_per_update=20", "logger=none"]


def test_the_example_map_trains_from_the_app(tmp_path):
    cfg = to_run_config(compose_cfg(BASE + TINY))
    assert (cfg.env.name, cfg.env.n_agents, cfg.env.routes) == ("custom", 2, [["S", "G"]])
    run(cfg, tmp_path)
    rows = read_rows(tmp_path / "train.csv")
    assert len(rows) == 8 and all(0.5 <= float(r["lambda"]) <= 1 for r in rows)  # lambda from the map
    for name in ("reward_curve.png", "heatmaps.png", "rollout.gif", "checkpoint.pt"):
        assert (tmp_path / name).stat().st_size > 0, name


def _map(tmp_path, text):
    path = tmp_path / "map.txt"
    path.write_text(text)
    return path


@pytest.mark.parametrize("overrides, message", [
    (["env.map_file=no/such/map.txt"], "env.map_file='no/such/map.txt' is not allowed: no such file"),
    (["env.routes=[[S,X]]"], "route ('S', 'X') names area 'X', but the map has areas ['G', 'S']"),
    (["env.routes=[[S]]"], "env.routes=[['S']] is not allowed: give [spawn letter, goal letter] pairs"),
    (["env.n_agents=null"], "env.n_agents is required with env=custom"),
])
def test_custom_map_errors_name_the_key(overrides, message):
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("(", r"\(").replace(")", r"\)")):
        to_run_config(compose_cfg(BASE + overrides))


def test_unreachable_goal_and_unknown_character(tmp_path):
    walled = _map(tmp_path, "#######\n#S.#.G#\n#..#..#\n#######\n")
    with pytest.raises(ValueError, match="unreachable goal"):
        to_run_config(compose_cfg(BASE[:1] + [f"env.map_file={walled}"] + BASE[2:]))
    odd = _map(tmp_path, "#####\n#S?G#\n#####\n")
    with pytest.raises(ValueError, match="unknown character '\\?'"):
        to_run_config(compose_cfg(BASE[:1] + [f"env.map_file={odd}"] + BASE[2:]))


def test_map_keys_only_with_custom():
    with pytest.raises(ValueError, match="env.map_file='x.txt' is not allowed: only read with env=custom"):
        to_run_config(compose_cfg(["env.map_file=x.txt"]))
