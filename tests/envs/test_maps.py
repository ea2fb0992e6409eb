"""Map files: a header of settings above an ASCII map is the whole scenario.

The packaged maps read from their files equal the scenarios the old per-map factories built (every field,
and the same seeded episodes); the header's settings, their overrides and every error naming its line."""
from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import pytest
import torch

import torchrl_damac.scenario as scenario_module
from torchrl_damac import make_env
from torchrl_damac.envs import SCENARIOS, MapFileError, RewardWeights, Scenario, get_scenario, parse_map

PACKAGE = Path(scenario_module.__file__).parent

# The paper's maps as they were before the header (envs/maps/*.txt held these rows only) and what the
# factories of envs/scenario.py passed to Scenario.from_ascii
OLD_ROWS = {
    "bottleneck": """
        #############
        #...........#
        #.SSSSSSSSS.#
        #.SSSSSSSSS.#
        #.SSSSSSSSS.#
        #...........#
        ######.######
        ######.######
        #...........#
        #.GGGGGGGGG.#
        #.GGGGGGGGG.#
        #...........#
        #############""",
    "crossing_corridor": """
        #######################
        #.LLLL.#########.RRRR.#
        #.LLLL.#########.RRRR.#
        #.LLLL.#########.RRRR.#
        #.LLLL.#########.RRRR.#
        #.LLLL.#########.RRRR.#
        #####..#########..#####
        #.....................#
        #.....................#
        #......#########......#
        #######################""",
    "open_room": """
        ##########
        #SS....GG#
        #SS....GG#
        #SS....GG#
        #SS....GG#
        ##########""",
}
OLD_FACTORIES = {
    "bottleneck": dict(routes=[("S", "G")], n_agents=3, max_steps=200),
    "crossing_corridor": dict(routes=[("L", "R"), ("R", "L")], n_agents=6, max_steps=400),
    "open_room": dict(routes=[("S", "G")], n_agents=1, max_steps=25),
}


def old_way(name: str, **overrides) -> Scenario:
    kwargs = dict(agent_radius=0.075, goal_radius=0.1, **OLD_FACTORIES[name])
    kwargs.update(overrides)
    return Scenario.from_ascii(name, OLD_ROWS[name], cell_size=0.25, **kwargs)


def rollout(env, steps=5, seed=3):
    """reset and ``steps`` seeded random steps: every tensordict, cloned."""
    g = torch.Generator().manual_seed(seed)
    td = env.reset()
    out = [td.clone()]
    for _ in range(steps):
        td["agents", "action"] = torch.randint(0, 5, td["agents", "position"].shape[:2], generator=g)
        td = env.step(td)
        out.append(td.clone())
        td = td["next"].clone()
    return out


@pytest.mark.parametrize("name", sorted(OLD_ROWS))
def test_packaged_maps_equal_the_old_factories(name):
    new, old = get_scenario(name), old_way(name)
    for f in dataclasses.fields(Scenario):
        assert getattr(new, f.name) == getattr(old, f.name), f.name
    assert new == old and new.walls.equal(old.walls) and new.solid_boxes.equal(old.solid_boxes)
    # the old factories took the same overrides
    assert get_scenario(name, n_agents=1, max_steps=20) == old_way(name, n_agents=1, max_steps=20)
    assert get_scenario(name, reward={"distance": 0.5}) == old_way(name, reward=RewardWeights(distance=0.5))


@pytest.mark.parametrize("name", sorted(OLD_ROWS))
def test_packaged_maps_give_the_old_episodes(name):
    new = rollout(make_env(name, num_envs=4, seed=7, domain_knowledge=True))
    old = rollout(make_env(old_way(name), num_envs=4, seed=7, domain_knowledge=True))
    for a, b in zip(new, old):
        assert sorted(a.keys(True, True), key=str) == sorted(b.keys(True, True), key=str)
        for key in a.keys(True, True):
            assert a[key].dtype == b[key].dtype and torch.equal(a[key], b[key]), key


def test_scenarios_are_the_map_files():
    assert sorted(SCENARIOS) == ["bottleneck", "crossing_corridor", "open_room"]
    assert SCENARIOS["bottleneck"] == PACKAGE / "envs" / "maps" / "bottleneck.txt"
    with pytest.raises(ValueError, match=r"unknown scenario 'maze'; known scenarios are \['bottleneck', "
                                         r"'crossing_corridor', 'open_room'\] \(the maps in .*envs/maps\)"):
        get_scenario("maze")


def test_a_file_added_to_the_maps_folder_is_a_scenario(tmp_path, monkeypatch):
    for path in SCENARIOS.values():
        (tmp_path / path.name).write_text(path.read_text())
    (tmp_path / "tiny.txt").write_text("# n_agents: 1\n# max_steps: 5\n# routes: S->G\n#####\n#S.G#\n#####\n")
    monkeypatch.setattr(scenario_module, "MAPS_DIR", tmp_path)
    assert "tiny" in SCENARIOS
    tiny = get_scenario("tiny")
    assert (tiny.name, tiny.n_agents, tiny.max_steps, tiny.routes[0].name) == ("tiny", 1, 5, "S->G")
    assert make_env("tiny", num_envs=2, seed=0).reset()["agents", "position"].shape == (2, 1, 2)


HEADER = """\
# A room: free comments start with '# ' too (Note the capital: a comment of words, then a colon, is fine)
# n_agents: 2
# max_steps: 30
# routes: S->G, G->S
# agent_radius: 0.05
# goal_radius: 0.2
# cell_size: 0.5
# reward: distance=0.2 collision=2, at_goal = 3
"""
ROOM = """\
#######
#SS.GG#
#######
"""


def test_every_header_setting_is_read():
    scenario = Scenario.from_map("room", HEADER + ROOM)
    assert (scenario.n_agents, scenario.max_steps, scenario.agent_radius, scenario.goal_radius,
            scenario.cell_size) == (2, 30, 0.05, 0.2, 0.5)
    assert scenario.reward == RewardWeights(distance=0.2, collision=2.0, at_goal=3.0)
    assert [r.name for r in scenario.routes] == ["S->G", "G->S"]
    assert scenario == Scenario.from_ascii("room", ROOM, routes=[("S", "G"), ("G", "S")], n_agents=2,
                                           max_steps=30, agent_radius=0.05, goal_radius=0.2, cell_size=0.5,
                                           reward=RewardWeights(0.2, 2.0, 3.0))
    parsed = parse_map(HEADER + ROOM)
    assert parsed.rows == ("#######", "#SS.GG#", "#######") and parsed.areas == ("G", "S")
    assert parsed.lines["n_agents"] == 2 and parsed.settings["routes"] == (("S", "G"), ("G", "S"))


def test_defaults_and_overrides():
    minimal = Scenario.from_map("room", "# n_agents: 1\n# max_steps: 9\n# routes: S->G\n" + ROOM)
    assert (minimal.agent_radius, minimal.goal_radius, minimal.cell_size, minimal.reward) == (
        0.075, 0.1, 0.25, RewardWeights())
    over = Scenario.from_map("room", HEADER + ROOM, n_agents=1, max_steps=None, routes="G->S",
                             reward={"at_goal": 0.5}, cell_size=0.25)
    assert (over.n_agents, over.max_steps, over.cell_size) == (1, 30, 0.25)
    assert [r.name for r in over.routes] == ["G->S"]
    assert over.reward == RewardWeights(distance=0.2, collision=2.0, at_goal=0.5)  # merged with the header's
    headerless = Scenario.from_map("room", ROOM, n_agents=1, max_steps=9, routes=[("S", "G")])
    assert headerless == minimal
    with pytest.raises(ValueError, match=r"unknown scenario option\(s\) \['agents'\]; allowed are"):
        Scenario.from_map("room", ROOM, agents=1)


def test_from_file_names_the_scenario_by_its_stem(tmp_path):
    path = tmp_path / "my_room.txt"
    path.write_text(HEADER + ROOM)
    assert Scenario.from_file(path) == Scenario.from_map("my_room", HEADER + ROOM)
    assert Scenario.from_file(path, name="other").name == "other"
    with pytest.raises(MapFileError, match=r"no map file '.*nothing\.txt'"):
        Scenario.from_file(tmp_path / "nothing.txt")


def _error(text, **overrides):
    with pytest.raises(MapFileError) as err:
        Scenario.from_map("m", text, source="map file 'm.txt'", **overrides)
    return str(err.value)


BASE = "# n_agents: 1\n# max_steps: 9\n# routes: S->G\n"


@pytest.mark.parametrize("text, message", [
    ("# agents: 3\n" + ROOM, "map file 'm.txt', line 1: unknown setting 'agents'; allowed are ['n_agents', "
                             "'max_steps', 'routes', 'agent_radius', 'goal_radius', 'cell_size', 'reward']"),
    ("# Note: a comment\n" + BASE + ROOM, "line 1: unknown setting 'Note'"),
    ("\n# n_agents: three\n" + ROOM, "map file 'm.txt', line 2: n_agents: 'three' is not allowed: an int"),
    ("# n_agents: 0\n" + ROOM, "line 1: n_agents: '0' is not allowed: an integer >= 1"),
    ("# max_steps: 2.5\n" + ROOM, "line 1: max_steps: '2.5' is not allowed: an integer >= 1"),
    ("# agent_radius: -1\n" + ROOM, "line 1: agent_radius: '-1' is not allowed: a finite number > 0"),
    ("# cell_size: nan\n" + ROOM, "line 1: cell_size: 'nan' is not allowed: a finite number > 0"),
    ("# routes: S-G\n" + ROOM, "line 1: routes: 'S-G' is not allowed: spawn->goal pairs of area letters"),
    ("# routes:\n" + ROOM, "line 1: routes: '' is not allowed: spawn->goal pairs"),
    ("# reward: speed=1\n" + ROOM, "line 1: reward: 'speed=1' is not allowed: weights as distance=W"),
    ("# reward: distance=-1\n" + ROOM, "line 1: reward: 'distance=-1' is not allowed"),
    (BASE + "# n_agents: 2\n" + ROOM, "line 4: n_agents is set twice (first on line 1)"),
    (BASE.replace("S->G", "S->X") + ROOM,
     "map file 'm.txt', line 3: route ('S', 'X') names area 'X', but the map has areas ['G', 'S']"),
    ("# n_agents: 1\n" + ROOM,
     "map file 'm.txt' does not set ['max_steps', 'routes']: add '# max_steps: 100', '# routes: S->G' to its "
     "header, above the map"),
    (BASE + ROOM + "# max_steps: 5\n",
     "line 7: a header line ('# max_steps: 5') below the map rows; settings and comments go above the map"),
    (BASE + "#######\n#S.?.G#\n#######\n",
     "line 5, column 4: unknown character '?'; allowed in map rows are '#' (wall), '.' (free) and letters"),
    ("#n_agents: 1\n" + ROOM,
     "line 1, column 3: unknown character '_'; allowed in map rows are '#' (wall), '.' (free) and letters "
     "(named free areas); a header line starts with '# '"),
    (BASE + "#######\n#S..G#\n#######\n",
     "line 5: a map row of 6 characters, but the first row (line 4) has 7; all rows must have the same"),
    (BASE, "map file 'm.txt' has no map rows"),
])
def test_map_file_errors_name_the_line_and_what_is_allowed(text, message):
    assert message in _error(text)


def test_a_bad_override_is_named():
    assert "route ('S', 'X') names area 'X', but the map has areas ['G', 'S']" in _error(BASE + ROOM,
                                                                                      routes=[("S", "X")])
    with pytest.raises(ValueError, match=r"routes=\['S'\] is not allowed: spawn->goal pairs"):
        Scenario.from_map("m", BASE + ROOM, routes=["S"])
    assert "spawn area box" in _error(BASE + ROOM, agent_radius=1.0)


def test_from_ascii_points_a_header_to_from_map():
    with pytest.raises(ValueError, match=r"unknown character ' '.*looks like a map file's header line, which "
                                         r"Scenario\.from_map and Scenario\.from_file read"):
        Scenario.from_ascii("m", BASE + ROOM, routes=[("S", "G")], n_agents=1, agent_radius=0.05, max_steps=9)


def _imports(path: Path) -> list[tuple[str, int, bool]]:
    """``(module, level, inside a function)`` of every import statement of a source file."""
    tree = ast.parse(path.read_text())
    inner = {id(node) for fn in ast.walk(tree) if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef))
             for node in ast.walk(fn) if node is not fn}
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            found.append((node.module or "", node.level, id(node) in inner))
        elif isinstance(node, ast.Import):
            found.extend((alias.name, 0, id(node) in inner) for alias in node.names)
    return found


def test_scenario_is_a_leaf_and_envs_and_domain_do_not_import_each_other_lazily():
    for module, level, _ in _imports(PACKAGE / "scenario.py"):
        assert level == 0 and not module.startswith("torchrl_damac"), module
    for package, other in (("envs", "domain"), ("domain", "envs")):
        for path in sorted((PACKAGE / package).glob("*.py")):
            for module, level, inside in _imports(path):
                relative = level == 2 and module.split(".")[0] == other
                absolute = module.startswith(f"torchrl_damac.{other}")
                assert not (inside and (relative or absolute)), f"{path.name} imports {other} in a function"
                assert not (package == "domain" and (relative or absolute)), f"domain/{path.name}: envs"
