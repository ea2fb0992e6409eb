"""Cost-to-go tables and lambda against hand-made numbers and a networkx reference; bad scenarios."""
import math
import re

import networkx as nx
import numpy as np
import pytest
import torch
from lambda_oracles import (
    H, ascii_rows, ascii_scenario, point_in, random_map, reference_graph, reference_lambda,
)

from torchrl_damac import Scenario, get_scenario
from torchrl_damac.envs import Route
from torchrl_damac.domain import (
    GridIndex, LambdaField, OccupancyGrid, lookup_lambda, rasterise, solve_all_pairs,
)
from torchrl_damac.domain.fields import check_routes

RADIUS_ = 0.075
CORRIDOR = ["######", "#S..G#", "######"]
ROOM = ["#####", "#S..#", "#...#", "#..G#", "#####"]
PILLAR = ["#####", "#S..#", "#.#.#", "#..G#", "#####"]


def field_lambda(field, pos_xy, goal_xy):
    """Lambda through the runtime lookup (torch), for lists of points."""
    pos = torch.tensor(pos_xy, dtype=torch.float64)
    goal = torch.tensor(goal_xy, dtype=torch.float64)
    index = GridIndex.from_grid(field.grid)
    return lookup_lambda(pos, goal, torch.from_numpy(field.lambda_table), index).numpy()


def field_cost(field, rows, a, b):
    """Cost from ASCII cell a to ASCII cell b."""
    i, j = field.free_index_of(point_in(rows, *a)), field.free_index_of(point_in(rows, *b))
    return field.cost[j, i]


# ----------------------------------------------------------------- hand numbers
def test_corridor_lambda_by_hand():
    field = LambdaField(ascii_scenario(CORRIDOR))
    assert math.isclose(field.c_max, 3 * H)  # the two end cells
    goal = point_in(CORRIDOR, 1, 4)
    lam = field_lambda(field, [point_in(CORRIDOR, 1, c, 0.3, 0.7) for c in (1, 2, 3, 4)], [goal] * 4)
    # lambda = 1 - c / (2 C_max) with c = 3h, 2h, h, 0 and C_max = 3h
    np.testing.assert_allclose(lam, [0.5, 2 / 3, 5 / 6, 1.0], atol=1e-6)


@pytest.mark.parametrize("floor, expected", [
    (0.0, [0.0, 1 / 3, 2 / 3, 1.0]),  # lambda = 1 - c / C_max
    (0.25, [0.25, 0.5, 0.75, 1.0]),  # lambda = 1 - 0.75 c / C_max
])
def test_corridor_lambda_floor_by_hand(floor, expected):
    field = LambdaField(ascii_scenario(CORRIDOR), floor=floor)
    goal = point_in(CORRIDOR, 1, 4)
    lam = field_lambda(field, [point_in(CORRIDOR, 1, c, 0.3, 0.7) for c in (1, 2, 3, 4)], [goal] * 4)
    np.testing.assert_allclose(lam, expected, atol=1e-6)


@pytest.mark.parametrize("floor", [-0.1, 1.0, "half", True])
def test_bad_lambda_floor_is_named(floor):
    with pytest.raises(ValueError, match=f"floor.*{floor!r}"):
        LambdaField(ascii_scenario(CORRIDOR), floor=floor)


@pytest.mark.parametrize("connectivity, solver, expected", [
    (8, "dijkstra", 2 * math.sqrt(2) * H),  # two diagonal moves
    (4, "dijkstra", 4 * H),
    (8, "bfs", 2 * H),  # two moves of unit cost
    (4, "bfs", 4 * H),
])
def test_open_room_corner_to_corner(connectivity, solver, expected):
    field = LambdaField(ascii_scenario(ROOM), connectivity=connectivity, solver=solver)
    assert math.isclose(field_cost(field, ROOM, (1, 1), (3, 3)), expected)
    assert math.isclose(field.c_max, expected)  # the corners are the farthest pair
    lam = field_lambda(field, [point_in(ROOM, 1, 1)], [point_in(ROOM, 3, 3)])
    np.testing.assert_allclose(lam, [0.5], atol=1e-6)


def test_no_corner_cutting():
    field = LambdaField(ascii_scenario(PILLAR))
    # around the pillar: 2 right + 2 down = 4h; cutting its corners would give h (2 + sqrt 2) = 0.854
    assert math.isclose(field_cost(field, PILLAR, (1, 1), (3, 3)), 4 * H)
    assert math.isclose(field_cost(field, PILLAR, (1, 2), (2, 3)), 2 * H)


def test_bottleneck_largest_cost_by_hand():
    field = LambdaField(get_scenario("bottleneck"))
    # top-left free corner to bottom-right free corner: (4 sqrt2 + 1) h to the opening, 3h through it,
    # (3 sqrt2 + 2) h to the corner
    assert math.isclose(field.c_max, H * (6 + 7 * math.sqrt(2)))


def test_wall_makes_lambda_follow_the_detour():
    """Bottleneck: the cell right above the wall and the goal right below it are 3 cells apart in a
    straight line, but the path goes through the opening: 3 cells sideways, 3 down, 3 back = 9h."""
    scenario = get_scenario("bottleneck")
    rows = ascii_rows("bottleneck")
    field = LambdaField(scenario)
    for col in (3, 9):
        above, below = (5, col), (8, col)
        straight = math.dist(point_in(rows, *above), point_in(rows, *below))
        assert math.isclose(straight, 3 * H)
        cost = field_cost(field, rows, above, below)
        assert math.isclose(cost, 9 * H)
        lam = field_lambda(field, [point_in(rows, *above)], [point_in(rows, *below)])
        np.testing.assert_allclose(lam, [1 - 9 * H / (2 * field.c_max)], atol=1e-6)
        assert lam[0] < 1 - straight / (2 * field.c_max) - 0.1
    # the opening's own cell above the wall is closer to the same goal than the cell above the goal
    assert field_cost(field, rows, (5, 6), (8, 3)) < field_cost(field, rows, (5, 3), (8, 3))


# ---------------------------------------------------------------- properties
@pytest.mark.parametrize("name", ["bottleneck", "crossing_corridor"])
def test_lambda_range_and_one_at_goal(name):
    field = LambdaField(get_scenario(name))
    lam = field.lambda_table
    assert lam.min() >= 0.5 and lam.max() <= 1.0 and lam.min() > 0
    np.testing.assert_array_equal(np.diag(lam), 1.0)
    off = lam[~np.eye(len(lam), dtype=bool)]
    assert off.max() < 1.0  # any other cell has a positive path cost


@pytest.mark.parametrize("name", ["bottleneck", "crossing_corridor"])
@pytest.mark.parametrize("solver", ["dijkstra", "bfs"])
def test_lambda_strictly_decreases_along_the_path(name, solver):
    scenario = get_scenario(name)
    field = LambdaField(scenario, solver=solver)
    r = scenario.agent_radius
    for route in scenario.routes:
        s, g = route.spawn[0], route.goal[-1]
        start, goal = (s[0] + r, s[3] - r), (g[2] - r, g[1] + r)  # far corners of the two areas
        path = field.path(start, goal)
        assert len(path) > 5
        lam = field_lambda(field, path.tolist(), [goal] * len(path))
        assert lam[-1] == 1.0
        assert (np.diff(lam) > 0).all(), lam  # increasing toward the goal = decreasing away from it
        steps = np.abs(np.diff(path, axis=0)) / field.grid.resolution
        assert np.all(np.isclose(steps, 0) | np.isclose(steps, 1)) and (steps.max(1) > 0.5).all()
        free = field.grid.free[field.grid.cell_of(path)]
        assert free.all()
        if solver == "dijkstra":
            length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
        else:
            length = H * (len(path) - 1)
        i, j = field.free_index_of(start), field.free_index_of(goal)
        assert math.isclose(field.cost[j, i], length)


@pytest.mark.slow  # networkx on many random maps
def test_equals_networkx_on_random_maps():
    rng = np.random.default_rng(0)
    checked = refused = 0
    for _ in range(40):
        rows = random_map(rng)
        s_cell = next((r, c) for r, row in enumerate(rows) for c, ch in enumerate(row) if ch == "S")
        g_cell = next((r, c) for r, row in enumerate(rows) for c, ch in enumerate(row) if ch == "G")
        for connectivity in (8, 4):
            graph = reference_graph(rows, connectivity)
            if not nx.has_path(graph, s_cell, g_cell):
                with pytest.raises(ValueError, match="unreachable goal"):
                    LambdaField(ascii_scenario(rows), connectivity=connectivity)
                refused += 1
                continue
            field = LambdaField(ascii_scenario(rows), connectivity=connectivity)
            lam_ref, c_max, _ = reference_lambda(rows, connectivity)
            assert math.isclose(field.c_max, c_max)
            cells = sorted(graph.nodes)
            pos = [point_in(rows, *p, *rng.uniform(0.01, 0.99, 2)) for p in cells for _ in cells]
            goal = [point_in(rows, *q, *rng.uniform(0.01, 0.99, 2)) for _ in cells for q in cells]
            expected = [lam_ref(p, q) for p in cells for q in cells]
            np.testing.assert_allclose(field_lambda(field, pos, goal), expected, atol=1e-6)
            checked += 1
    assert checked >= 20 and refused >= 1  # both branches ran


@pytest.mark.parametrize("name", ["bottleneck", "crossing_corridor"])
def test_user_solver_networkx_equals_builtin(name):
    def networkx_solver(free, goal):
        ny, nx_ = free.shape
        graph = nx.grid_2d_graph(ny, nx_)
        graph.remove_nodes_from([tuple(c) for c in np.argwhere(~free)])
        for a, b in graph.edges:
            graph.edges[a, b]["weight"] = H
        for r, c in list(graph.nodes):
            for dc in (1, -1):
                if (r + 1, c + dc) in graph and (r + 1, c) in graph and (r, c + dc) in graph:
                    graph.add_edge((r, c), (r + 1, c + dc), weight=H * math.sqrt(2))
        out = np.full(free.shape, np.inf)
        for cell, d in nx.single_source_dijkstra_path_length(graph, goal).items():
            out[cell] = d
        return out

    scenario = get_scenario(name)
    builtin = LambdaField(scenario)
    user = LambdaField(scenario, solver=networkx_solver)
    np.testing.assert_allclose(user.cost, builtin.cost, rtol=1e-12)
    np.testing.assert_allclose(user.lambda_table, builtin.lambda_table, atol=1e-7)
    r = scenario.agent_radius
    s, g = scenario.routes[0].spawn[0], scenario.routes[0].goal[0]
    path = user.path((s[0] + r, s[3] - r), (g[2] - r, g[1] + r))  # greedy descent of the user field
    assert math.isclose(np.linalg.norm(np.diff(path, axis=0), axis=1).sum(),
                        builtin.cost[builtin.free_index_of(path[-1]), builtin.free_index_of(path[0])])


@pytest.mark.parametrize("h", [0.05, 0.1, 0.125, 0.2, 0.3, 0.5, 0.8])
def test_bottleneck_opening_stays_open_at_any_resolution(h):
    """The opening is 0.25 wide (agent diameter 0.15): no grid may close it. (A rule on cell centres would
    at h = 0.125, 0.15 or 0.2, where no cell centre falls in the 0.1-wide band that agent centres can use.)"""
    field = LambdaField(get_scenario("bottleneck"), resolution=h)  # raises if the goal were unreachable
    start, goal = (-1.0, 1.0), (1.0, -1.0)
    cost = field.cost[field.free_index_of(goal), field.free_index_of(start)]
    assert math.isfinite(cost) and cost >= math.dist(start, goal) - 2 * math.sqrt(2) * h
    path = field.path(start, goal)
    assert (np.abs(np.diff(path, axis=0)) < 1.5 * h).all() and field.grid.free[field.grid.cell_of(path)].all()


def gap_scenario(gap):
    """Two rooms split by the wall x in [0.95, 1.05], with one opening of width ``gap``
    at y in [0.44, 0.44 + gap]."""
    walls = ((0.95, 0.0, 1.05, 0.44), (0.95, 0.44 + gap, 1.05, 1.0))
    return Scenario(name="gap", bounds=(0.0, 0.0, 2.0, 1.0), wall_boxes=walls, n_agents=1,
                    agent_radius=RADIUS_,
                    routes=(Route(spawn=((0.1, 0.1, 0.5, 0.9),), goal=((1.5, 0.1, 1.9, 0.9),)),),
                    max_steps=10)


@pytest.mark.parametrize("h", [0.1, 0.25, 0.5])
def test_a_gap_wider_than_an_agent_stays_open(h):
    field = LambdaField(gap_scenario(0.16), resolution=h)  # centres can pass in a 0.01-wide band
    cost = field.cost[field.free_index_of((1.7, 0.5)), field.free_index_of((0.3, 0.5))]
    assert math.isfinite(cost) and cost >= 1.4 - 2 * h  # at least the straight distance, up to a cell per end


# ----------------------------------------------------------------- bad input


@pytest.mark.parametrize("h", [0.1, 0.25, 0.5])
def test_unreachable_goal_behind_a_narrow_gap(h):
    with pytest.raises(ValueError, match=r"unreachable goal: goal cell .* cannot be reached from spawn "
                                         r"cell .*No passage between them is wider than an agent's "
                                         r"diameter 0.15"):
        LambdaField(gap_scenario(0.14), resolution=h)


def test_unreachable_goal_names_cells_and_wall():
    rows = ["#######", "#S.#.G#", "#..#..#", "#######"]
    scenario = ascii_scenario(rows)
    wall = next(k for k, b in enumerate(scenario.wall_boxes) if b[0] == -0.125 and b[2] == 0.125)  # column 3
    with pytest.raises(ValueError, match=rf"unreachable goal: goal cell \(row 2, col 5\) "
                                         rf"centred at \(0.500, 0.125\) "
                                         rf"cannot be reached from spawn cell \(row 2, col 1\) centred at "
                                         rf"\(-0.500, 0.125\).*crosses wall {wall} "):
        LambdaField(scenario)


@pytest.mark.parametrize("kind", ["goal", "spawn"])
def test_blocked_goal_or_spawn_cell(kind):
    """rasterise never blocks an area cell of a valid Scenario; check_routes guards grids made otherwise."""
    scenario = ascii_scenario(ROOM)
    grid = rasterise(scenario)
    cell = (1, 3) if kind == "goal" else (3, 1)  # grid (row, col) of G / S: ROOM's row 3 / row 1 from the top
    free = grid.free.copy()
    free[cell] = False
    edited = OccupancyGrid(grid.origin, grid.resolution, free,
                           grid.joined_x & free[:, :-1] & free[:, 1:],
                           grid.joined_y & free[:-1, :] & free[1:, :])
    with pytest.raises(ValueError, match=rf"blocked {kind} cell: cell \(row {cell[0]}, col {cell[1]}\)"):
        check_routes(scenario, edited, solve_all_pairs(edited))
    check_routes(scenario, grid, solve_all_pairs(grid))  # the unedited grid passes


def test_bad_connectivity_and_solver():
    scenario = ascii_scenario(ROOM)
    with pytest.raises(ValueError, match="connectivity must be 4 or 8"):
        LambdaField(scenario, connectivity=6)
    with pytest.raises(ValueError, match=r"unknown solver 'astar'; allowed are \['dijkstra', 'bfs'\]"):
        LambdaField(scenario, solver="astar")
    with pytest.raises(TypeError, match="solver must be one of"):
        LambdaField(scenario, solver=3)


@pytest.mark.parametrize("bad, match", [
    (lambda free, goal: np.zeros((2, 2)), r"shape \(2, 2\).*must return shape \(5, 5\)"),
    (lambda free, goal: -np.ones(free.shape), "must be >= 0"),
    (lambda free, goal: np.full(free.shape, np.nan), "must be >= 0"),
    (lambda free, goal: np.ones(free.shape), "cost-to-go at the goal must be 0"),
])
def test_bad_user_solver_output(bad, match):
    with pytest.raises(ValueError, match=match):
        LambdaField(ascii_scenario(ROOM), solver=bad)


def test_table_memory_guard():
    with pytest.raises(ValueError, match="max_table_entries"):
        LambdaField(get_scenario("bottleneck"), resolution=0.01)
    with pytest.raises(ValueError, match="n_free\\^2"):
        LambdaField(ascii_scenario(ROOM), max_table_entries=10)


def test_a_table_too_large_names_the_arguments_and_a_resolution_that_fits():
    scenario = get_scenario("bottleneck")
    with pytest.raises(ValueError) as err:
        LambdaField(scenario, resolution=0.02, max_table_entries=10_000)
    message = str(err.value)
    assert "\n" not in message and "resolution=" in message and "max_table_entries=" in message
    fit = float(re.search(r"\(([0-9.]+) or coarser fits", message).group(1))
    assert fit > 0.02 and rasterise(scenario, fit).n_free ** 2 <= 10_000  # the suggestion fits
    LambdaField(scenario, resolution=fit, max_table_entries=10_000)


def test_user_solver_orientation_is_cost_to_go():
    """An asymmetric user cost (climbing costs 3 per cell, descending 1) shows that lambda reads the cost
    from the agent's cell *to* its goal, not the reverse."""
    def uphill_solver(free, goal):
        rows, cols = np.indices(free.shape)
        dy = goal[0] - rows  # > 0: the goal is above (grid row 0 is the bottom)
        return H * (np.abs(cols - goal[1]) + np.where(dy > 0, 3, 1) * np.abs(dy))

    field = LambdaField(ascii_scenario(ROOM), solver=uphill_solver)
    low, high = point_in(ROOM, 3, 1), point_in(ROOM, 1, 1)  # ASCII row 3 is below row 1
    assert math.isclose(field.c_max, H * (2 + 3 * 2))  # bottom corner to the opposite top corner
    lam = field_lambda(field, [low, high], [high, low])
    np.testing.assert_allclose(
        lam, [1 - 3 * 2 * H / (2 * field.c_max), 1 - 2 * H / (2 * field.c_max)], atol=1e-6
    )
