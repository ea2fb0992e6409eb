"""A new map is one file: trained from the app by ``env.map_file=PATH`` (a file anywhere) or by
``env=STEM`` / ``env.name=STEM`` (a file in the package's maps folder), with no code and no config file."""
from __future__ import annotations

import dataclasses
import sys
from importlib import resources

import pytest
import yaml
from test_app import compose_cfg, read_rows

import torchrl_damac.scenario as scenario_module
from torchrl_damac.scenario import SCENARIOS
from torchrl_damac.train.app import main, run, to_run_config
from torchrl_damac.train.builders import build_scenario
from torchrl_damac.train.overrides import check_overrides, group_options

#: a map with its settings in its header: what a new map is
CORRIDOR = """\
# A short corridor: one agent walks from the S cells to the G cells.
# n_agents: 1
# max_steps: 10
# routes: S->G
# agent_radius: 0.075
#########
#SS...GG#
#SS...GG#
#########
"""
#: the smallest run the app allows: two episodes side by side, one evaluation episode before and after
SMALLEST = ["algo=damac", "train.episodes=2", "env.num_envs=2", "train.eval_every=0",
            "train.checkpoint_every=0", "train.eval_episodes=1", "train.heatmap_episodes=1",
            "train.batch_size=8", "train.buffer_size=64", "train.steps_per_update=10", "train.figures=none",
            "train.progress=false", "logger=none"]


def _app(monkeypatch, run_dir, *overrides):
    """``damac-train *overrides`` in this process (so that it sees a maps folder the test patched)."""
    monkeypatch.setattr(sys, "argv", ["damac-train", *overrides, f"hydra.run.dir={run_dir}"])
    main()
    return yaml.safe_load((run_dir / "config.yaml").read_text())


def _trained(run_dir):
    rows = read_rows(run_dir / "train.csv")
    assert [r["episode"] for r in rows] == ["1", "2"]
    assert all(0.5 <= float(r["lambda"]) <= 1 for r in rows)  # lambda from the map's A* field
    assert int(rows[-1]["updates"]) > 0
    assert [r["episode"] for r in read_rows(run_dir / "eval.csv")] == ["0", "2"]


@pytest.mark.slow  # trains through the app (two episodes)
def test_a_map_file_anywhere_trains_with_one_key(tmp_path, monkeypatch):
    path = tmp_path / "corridor.txt"
    path.write_text(CORRIDOR)
    saved = _app(monkeypatch, tmp_path / "run", f"env.map_file={path}", *SMALLEST)  # env=custom implied
    assert (saved["env"]["name"], saved["env"]["map_file"]) == ("custom", str(path))
    _trained(tmp_path / "run")
    cfg = to_run_config(compose_cfg(["env=custom", f"env.map_file={path}", *SMALLEST]))  # the same config
    assert dataclasses.asdict(cfg.env) == saved["env"]
    scenario = build_scenario(cfg)
    assert (scenario.name, scenario.n_agents, scenario.max_steps) == ("corridor", 1, 10)


@pytest.fixture
def maps_folder(tmp_path, monkeypatch):
    """The package's maps folder as a copy in ``tmp_path`` (torchrl_damac.scenario.MAPS_DIR points there)."""
    folder = tmp_path / "maps"
    folder.mkdir()
    for path in SCENARIOS.values():
        (folder / path.name).write_text(path.read_text())
    monkeypatch.setattr(scenario_module, "MAPS_DIR", folder)
    return folder


@pytest.mark.slow  # trains through the app (two episodes)
def test_a_map_file_added_to_the_maps_folder_trains_by_its_name(tmp_path, maps_folder, monkeypatch):
    """The issue's test: one file in the maps folder, and ``damac-train env=<its stem>`` trains on it."""
    (maps_folder / "corridor.txt").write_text(CORRIDOR)
    saved = _app(monkeypatch, tmp_path / "run", "env=corridor", *SMALLEST)
    assert saved["env"]["name"] == "corridor"
    _trained(tmp_path / "run")
    cfg = to_run_config(compose_cfg(["env.name=corridor", *SMALLEST]))  # the key form: the same config
    assert cfg.env.name == "corridor" and build_scenario(cfg).max_steps == 10
    run(cfg, tmp_path / "by_name")
    _trained(tmp_path / "by_name")


def test_the_env_group_is_the_maps_folder(maps_folder):
    """``env=`` offers every map of the folder, ``custom`` and ``vmas``, from no config file but custom.yaml
    and vmas.yaml; another name is refused in one line that names them."""
    (maps_folder / "corridor.txt").write_text(CORRIDOR)
    assert sorted(f.name for f in resources.files("torchrl_damac.conf").joinpath("env").iterdir()
                  if f.name.endswith(".yaml")) == ["custom.yaml", "vmas.yaml"]
    assert {"bottleneck", "corridor", "crossing_corridor", "custom", "open_room", "vmas"} <= set(
        group_options("env"))
    check_overrides(["env=corridor"])
    check_overrides(["-m", "env=corridor,open_room"])
    with pytest.raises(ValueError) as err:
        check_overrides(["env=maze"])
    message = str(err.value)
    assert message.startswith("env=maze is not allowed: known env configs are ['bottleneck', 'corridor', "
                              "'crossing_corridor', 'custom', 'open_room'") and "\n" not in message
    assert message.endswith("or a map file of your own: env.map_file=PATH")


def test_header_settings_and_their_overrides_from_the_app(tmp_path, maps_folder):
    (maps_folder / "corridor.txt").write_text(CORRIDOR)
    header = build_scenario(to_run_config(compose_cfg(["env.name=corridor"])))
    assert (header.n_agents, header.max_steps, header.agent_radius, header.cell_size) == (1, 10, 0.075, 0.25)
    over = build_scenario(to_run_config(compose_cfg(["env.name=corridor", "env.max_steps=20",
                                                     "env.n_agents=2", "env.cell_size=0.5",
                                                     "env.routes=[[G,S]]"])))
    assert (over.n_agents, over.max_steps, over.cell_size, over.routes[0].name) == (2, 20, 0.5, "G->S")


def test_the_shipped_maps_by_group_and_by_name():
    """``env=bottleneck`` (the entry register_configs stores) and ``env.name=bottleneck`` are one config,
    its cell side recorded as before map files had headers (a sweep's resume=auto compares saved configs)."""
    for name, (n_agents, max_steps) in {"bottleneck": (3, 200), "crossing_corridor": (6, 400),
                                        "open_room": (1, 25)}.items():
        by_group = to_run_config(compose_cfg([f"env={name}"]))
        by_name = to_run_config(compose_cfg([f"env.name={name}"]))
        assert by_group.env == by_name.env and by_group.env.name == name and by_group.env.cell_size == 0.25
        scenario = build_scenario(by_group)
        assert (scenario.name, scenario.n_agents, scenario.max_steps) == (name, n_agents, max_steps)
        assert build_scenario(to_run_config(compose_cfg([f"env={name}", "env.max_steps=50"]))).max_steps == 50


def test_an_unknown_map_lists_the_maps(maps_folder):
    (maps_folder / "corridor.txt").write_text(CORRIDOR)
    with pytest.raises(ValueError, match=r"config env\.name='maze' is not allowed: known scenarios are "
                                         r"\['bottleneck', 'corridor', 'crossing_corridor', 'open_room'\]"):
        to_run_config(compose_cfg(["env.name=maze"]))


def test_a_bad_map_in_the_folder_names_its_file_and_line(maps_folder):
    (maps_folder / "broken.txt").write_text(CORRIDOR.replace("# max_steps: 10", "# max_steps: ten"))
    with pytest.raises(ValueError, match=r"^config env\.name='broken': map file 'broken\.txt', line 3: "
                                         r"max_steps: 'ten' is not allowed: an integer >= 1"):
        to_run_config(compose_cfg(["env.name=broken"]))
