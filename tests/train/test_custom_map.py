"""`env.map_file=PATH` (or `env=custom env.map_file=PATH`): training on a map file of your own from the app,
and its errors.

The example map's header sets its agents, episode length and routes, so one key names the map; the
command line of before (env.routes, env.n_agents, env.max_steps given) still works and overrides it."""
from __future__ import annotations

import re
from pathlib import Path

import pytest
from test_app import compose_cfg, read_rows

from torchrl_damac.train.app import run, to_run_config

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "maps" / "two_doors.txt"
ONE_KEY = ["env=custom", f"env.map_file={EXAMPLE}"]
BASE = [*ONE_KEY, "env.max_steps=20"]  # shorter episodes than the header's 100
#: the command line before map files had headers: every setting a key
OLD_KEYS = ["env=custom", f"env.map_file={EXAMPLE}", "env.routes=[[S,G]]", "env.n_agents=2",
            "env.max_steps=100"]
TINY = ["train.episodes=8", "train.eval_every=4", "train.checkpoint_every=4", "train.batch_size=64",
        "train.buffer_size=2000", "train.eval_episodes=2", "train.progress=false", "env.num_envs=4",
        "train.steps_per_update=20", "logger=none"]


def test_one_key_names_a_map_file_and_the_old_keys_still_work():
    from torchrl_damac.train.builders import build_scenario

    one = build_scenario(to_run_config(compose_cfg(ONE_KEY)))
    assert (one.name, one.n_agents, one.max_steps) == ("two_doors", 2, 100)
    assert [r.name for r in one.routes] == ["S->G"]
    assert build_scenario(to_run_config(compose_cfg(OLD_KEYS))) == one
    over = build_scenario(to_run_config(compose_cfg([*ONE_KEY, "env.n_agents=3", "env.max_steps=40",
                                                     "env.routes=[[G,S]]", "env.agent_radius=0.05"])))
    assert (over.n_agents, over.max_steps, over.agent_radius, [r.name for r in over.routes]) == (
        3, 40, 0.05, ["G->S"])


@pytest.mark.slow  # trains through the app
def test_the_example_map_trains_from_the_app(tmp_path):
    cfg = to_run_config(compose_cfg(BASE + TINY))
    assert (cfg.env.name, cfg.env.map_file, cfg.env.n_agents, cfg.env.routes) == (
        "custom", str(EXAMPLE), None, None)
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
    (["env.routes=[[S,X]]"], "config env.routes=[['S', 'X']] is not allowed: route ('S', 'X') names area "
                             "'X', but the map has areas ['G', 'S']"),
    (["env.routes=[[S]]"], "env.routes=[['S']] is not allowed: give [spawn letter, goal letter] pairs"),
])
def test_custom_map_errors_name_the_key(overrides, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        to_run_config(compose_cfg(BASE + overrides))


@pytest.mark.parametrize("missing, message", [
    ("n_agents", "config env.n_agents is required with env=custom: the map file '{map}' has no "
                 "'# n_agents: 2' header line (add it above the map, or give env.n_agents=2)"),
    ("max_steps", "config env.max_steps is required with env=custom: the map file '{map}' has no "
                  "'# max_steps: 100' header line"),
    ("routes", "config env.routes is required with env=custom: the map file '{map}' has no '# routes: S->G' "
               "header line (add it above the map, or give env.routes='[[S,G]]')"),
])
def test_a_map_file_without_a_header_needs_the_keys(tmp_path, missing, message):
    """A headerless map file (the format before headers) trains with the keys given; a missing one named."""
    headerless = _map(tmp_path, "\n".join(line for line in EXAMPLE.read_text().splitlines()
                                          if not line.startswith("# ")))
    keys = {"n_agents": "env.n_agents=2", "max_steps": "env.max_steps=100", "routes": "env.routes=[[S,G]]"}
    given = ["env=custom", f"env.map_file={headerless}"]
    with pytest.raises(ValueError, match=re.escape(message.format(map=headerless))):
        to_run_config(compose_cfg(given + [v for k, v in keys.items() if k != missing]))
    from torchrl_damac.train.builders import build_scenario

    old = build_scenario(to_run_config(compose_cfg(given + list(keys.values()))))
    assert old == build_scenario(to_run_config(compose_cfg(ONE_KEY))).replace(name="map")


def test_a_bad_header_line_is_named_with_the_key(tmp_path):
    bad = _map(tmp_path, "# n_agents: two\n" + EXAMPLE.read_text())
    with pytest.raises(ValueError, match=re.escape(f"config env.map_file='{bad}': map file '{bad}', line 1: "
                                                   "n_agents: 'two' is not allowed: an integer >= 1")):
        to_run_config(compose_cfg(["env=custom", f"env.map_file={bad}"]))


@pytest.mark.parametrize("override, message", [
    ("env.cell_size=0", r"^config env\.cell_size=0\.0 is not allowed: must be a finite number > 0"),
    ("env.lambda_resolution=0", r"^config env\.lambda_resolution=0\.0 is not allowed: must be a finite "),
    ("env.lambda_resolution=-1", r"^config env\.lambda_resolution=-1\.0 is not allowed: must be a finite "),
    ("env.lambda_resolution=5", r"^config env\.lambda_resolution=5\.0 is not allowed: must be <= 1\.25"),
    ("env.lambda_resolution=0.01", r"^config env\.lambda_resolution=0\.01 is not allowed: the lambda table "
                                   r"would hold .* more than the 5e\+07 allowed; 0\.\d+ or coarser fits"),
])
def test_bad_map_cell_and_lambda_resolution_name_their_key(override, message):
    """Each names the key a user sets (not the map file, the argument ``resolution`` or
    ``max_table_entries``)."""
    with pytest.raises(ValueError) as err:
        to_run_config(compose_cfg(BASE + [override]))
    assert re.search(message, str(err.value)), str(err.value)
    assert "\n" not in str(err.value) and "max_table_entries" not in str(err.value)
    assert "env.map_file" not in str(err.value)


def test_a_run_computes_the_maps_lambda_table_once(monkeypatch):
    """Validating the config, the training env with its transform, the evaluation env and a lambda figure
    of the same map share one table (a 70 x 70 map's costs several seconds each time)."""
    from torchrl_damac.domain import AStarLambda, LambdaField, fields
    from torchrl_damac.train.builders import build_env

    fields.clear_field_cache()
    solve, calls = fields.solve_all_pairs, []
    monkeypatch.setattr(fields, "solve_all_pairs",
                        lambda *a, **kw: calls.append(a[0].shape) or solve(*a, **kw))
    cfg = to_run_config(compose_cfg(BASE + TINY))  # validation builds the map's field
    env, eval_env = build_env(cfg, 4, seed=0), build_env(cfg, 2, seed=1)
    LambdaField(env.scenario, connectivity=cfg.env.lambda_connectivity,
                floor=cfg.env.lambda_floor)  # as a lambda figure builds it
    assert len(calls) == 1
    lam = env.transform
    assert isinstance(lam, AStarLambda)
    assert lam.lambda_table.data_ptr() == eval_env.transform.lambda_table.data_ptr()
    assert env.reset()[("agents", "lambda")].shape == (4, 2, 1)


def test_unreachable_goal_and_unknown_character(tmp_path):
    header = "# n_agents: 2\n# max_steps: 20\n# routes: S->G\n"
    walled = _map(tmp_path, header + "#######\n#S.#.G#\n#..#..#\n#######\n")
    with pytest.raises(ValueError, match="unreachable goal"):
        to_run_config(compose_cfg(["env=custom", f"env.map_file={walled}"]))
    odd = _map(tmp_path, header + "#####\n#S?G#\n#####\n")
    with pytest.raises(ValueError, match=re.escape(f"map file '{odd}', line 5, column 3: unknown character")):
        to_run_config(compose_cfg(["env=custom", f"env.map_file={odd}"]))


def test_a_map_file_alone_means_env_custom():
    """``damac-train env.map_file=PATH`` is ``env=custom env.map_file=PATH``; a choice of map, a resume (which
    keeps its run's env) or no map file leaves the command line as it is."""
    from torchrl_damac.train.overrides import with_map_file_env

    assert with_map_file_env(["seed=1", f"env.map_file={EXAMPLE}"]) == [
        "env=custom", "seed=1", f"env.map_file={EXAMPLE}"]
    assert with_map_file_env(["-m", "env.map_file=a.txt,b.txt", "resume=auto"]) == [
        "-m", "env=custom", "env.map_file=a.txt,b.txt", "resume=auto"]
    for kept in (["env=custom", "env.map_file=a.txt"], ["env.name=custom", "env.map_file=a.txt"],
                 ["env=open_room", "env.map_file=a.txt"], ["resume=runs/a", "env.map_file=a.txt"],
                 ["seed=1"]):
        assert with_map_file_env(kept) == kept
    one = to_run_config(compose_cfg(with_map_file_env([f"env.map_file={EXAMPLE}"])))
    assert one == to_run_config(compose_cfg(ONE_KEY)) and one.env.name == "custom"


def test_a_map_file_and_a_map_of_the_package_is_refused():
    message = ("config env.map_file='x.txt' is not allowed: only read with env.name=custom, and "
               "env.name=open_room is a map of the package; give one map: env=open_room or "
               "env.map_file=x.txt (alone)")
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        to_run_config(compose_cfg(["env=open_room", "env.map_file=x.txt"]))
