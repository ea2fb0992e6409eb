"""Cost-to-go fields on an occupancy grid and their normalisation into lambda (Algorithm 2).

The paper runs A* from each agent to its goal. Since lambda is wanted at *every* cell an agent may
visit, for *every* goal an episode may draw, the whole table is computed once per scenario: the
shortest-path cost between every pair of free cells (Dijkstra from every cell, i.e. A* with a zero
heuristic, through :func:`scipy.sparse.csgraph.dijkstra`). At step time lambda is then one gather:
``lambda[..., i] = table[goal_cell[..., i], position_cell[..., i]]`` (:func:`lookup_lambda`).

Graph (:func:`grid_graph`): nodes are the free cells; 4-connected moves between *joined*
side-by-side cells (:mod:`~torchrl_damac.domain.grid`) cost ``h`` (the cell side, world units);
8-connected adds diagonal moves of cost ``sqrt(2) h``, allowed only when the 2 x 2 block around
the move is free and joined on all four inner sides (no cutting a wall's corner). At the default
resolution this is the usual grid graph of the ASCII map.

Solvers (``solver=``): ``"dijkstra"`` (default, the costs above), ``"bfs"`` (breadth-first: every
move costs ``h``, so the cost is the number of moves times ``h``; computed as scipy's unweighted
shortest paths, which are breadth-first distances), or a callable
``solver(free: bool ndarray [ny, nx], goal: (row, col)) -> cost ndarray [ny, nx]`` returning the
cost-to-go from every cell to ``goal`` (``0`` at the goal, ``>= 0``, ``inf`` where unreachable;
values at blocked cells are ignored). A user solver sees only the free mask, not which
side-by-side cells are joined (at the default resolution every pair of free neighbours is).

Normalisation (our reading of Algorithm 2, lines 5-7). With ``c`` the shortest-path cost from the
agent's cell to its goal cell and ``C_max`` the largest finite cost between any two free cells of
the scenario ("the largest possible cost within the environment"):

.. math::

    \\lambda = \\frac{(C_{max} - c) + C_{max}}{2 C_{max}} = 1 - \\frac{c}{2 C_{max}}
    \\in [1/2, 1] \\subset (0, 1]

i.e. the path cost is turned into a utility ``C_max - c`` (>= 0), the largest cost is added and the
sum is divided by ``2 C_max``. Then lambda is 1 exactly at the goal cell and strictly decreases with
the path cost. (The literal ``(c + C_max) / (2 C_max)`` would also lie in ``[1/2, 1]`` but would
*grow* with the distance to the goal, rewarding agents for walking away from it, so it cannot be
meant.) A cell from which the goal cell cannot be reached on the grid (a pocket off every
spawn-to-goal route; construction checks that every spawn cell reaches every goal cell of its
route) is given ``c = C_max``, the worst reachable value, ``lambda = 1/2``. If the grid has a single
free cell, ``C_max = 0`` and lambda is 1.

``floor`` generalises the ``1/2``: ``lambda = 1 - (1 - floor) c / C_max`` takes the value ``floor`` at
``c = C_max``; ``floor = 1/2`` (default) is Algorithm 2, ``floor = 0`` spreads lambda over ``[0, 1]``
(twice the slope per unit of path; lambda is then 0 at the farthest cells, outside the paper's
``(0, 1]``).
"""
from __future__ import annotations

import dataclasses
import functools
import math
from typing import Callable, NamedTuple, Union

import numpy as np
import torch
from scipy import sparse
from scipy.sparse import csgraph

from ..scenario import RewardWeights, Scenario
from .grid import OccupancyGrid, ResolutionError, rasterise
from .walls import WallMap

__all__ = [
    "GridIndex", "LambdaField", "SolverFn", "check_routes", "clear_field_cache", "grid_graph",
    "lambda_of_cost", "lookup_lambda", "normalise_costs",
    "solve_all_pairs",
]

#: ``solver(free [ny, nx] bool, goal (row, col)) -> cost-to-go grid [ny, nx]`` (inf where unreachable).
SolverFn = Callable[[np.ndarray, tuple[int, int]], np.ndarray]
Solver = Union[str, SolverFn]

BUILTIN_SOLVERS = ("dijkstra", "bfs")
DEFAULT_MAX_TABLE_ENTRIES = 50_000_000


def _check_connectivity(connectivity) -> int:
    if isinstance(connectivity, bool) or connectivity not in (4, 8):
        raise ValueError(f"connectivity must be 4 or 8 (grid neighbours of a cell), got {connectivity!r}")
    return int(connectivity)


def _check_solver(solver) -> Solver:
    if isinstance(solver, str):
        if solver not in BUILTIN_SOLVERS:
            raise ValueError(
                f"unknown solver {solver!r}; allowed are {list(BUILTIN_SOLVERS)} or a callable "
                f"solver(free_mask [ny, nx] bool, goal (row, col)) -> cost grid [ny, nx]"
            )
        return solver
    if not callable(solver):
        raise TypeError(
            f"solver must be one of {list(BUILTIN_SOLVERS)} or a callable "
            f"solver(free_mask [ny, nx] bool, goal (row, col)) -> cost grid [ny, nx], got {solver!r}"
        )
    return solver


def grid_graph(grid: OccupancyGrid, connectivity: int = 8) -> sparse.csr_matrix:
    """The free cells as a symmetric weighted graph ``[n_free, n_free]`` (node = free index).

    Edges (world-unit weights): ``h`` between two *joined* side-by-side cells (see
    :mod:`torchrl_damac.domain.grid`); with ``connectivity=8`` also ``sqrt(2) h`` between diagonal
    cells whose 2 x 2 block is all free and joined around (no cutting a wall's corner).
    """
    connectivity = _check_connectivity(connectivity)
    h, (ny, nx) = grid.resolution, grid.shape
    flat = np.arange(ny * nx).reshape(ny, nx)
    jx, jy = grid.joined_x, grid.joined_y  # [ny, nx - 1], [ny - 1, nx]
    pairs = [(flat[:, :-1][jx], flat[:, 1:][jx], h), (flat[:-1, :][jy], flat[1:, :][jy], h)]
    if connectivity == 8:
        # 2 x 2 block with lower-left (r, c): bottom, top, left and right sides all joined
        block = jx[:-1, :] & jx[1:, :] & jy[:, :-1] & jy[:, 1:]  # [ny - 1, nx - 1]
        diagonal = h * math.sqrt(2.0)
        pairs.append((flat[:-1, :-1][block], flat[1:, 1:][block], diagonal))  # up-right
        pairs.append((flat[:-1, 1:][block], flat[1:, :-1][block], diagonal))  # up-left
    src = np.concatenate([grid.free_index[a] for a, _, _ in pairs])
    dst = np.concatenate([grid.free_index[b] for _, b, _ in pairs])
    weight = np.concatenate([np.full(a.size, w) for a, _, w in pairs])
    n = grid.n_free
    graph = sparse.coo_matrix(
        (np.concatenate([weight, weight]), (np.concatenate([src, dst]), np.concatenate([dst, src]))),
        shape=(n, n),
    )
    return graph.tocsr()


def _user_field(solver: SolverFn, grid: OccupancyGrid, goal: int) -> np.ndarray:
    """Call a user solver for free cell ``goal`` and return its costs at the free cells ``[n_free]``."""
    ny, nx = grid.shape
    flat = grid.free_cells[goal]
    row, col = divmod(int(flat), nx)
    name = getattr(solver, "__name__", repr(solver))
    out = np.asarray(solver(grid.free.copy(), (row, col)), dtype=np.float64)
    if out.shape != (ny, nx):
        raise ValueError(
            f"solver {name} returned a cost grid of shape {out.shape} for goal (row {row}, col {col}); "
            f"it must return shape {(ny, nx)} (the occupancy grid's [ny, nx])"
        )
    values = out.reshape(-1)[grid.free_cells]
    if np.isnan(values).any() or (values < 0).any():
        bad = np.flatnonzero(np.isnan(values) | (values < 0))[0]
        br, bc = divmod(int(grid.free_cells[bad]), nx)
        raise ValueError(
            f"solver {name} returned cost {values[bad]!r} at free cell (row {br}, col {bc}) for goal "
            f"(row {row}, col {col}); costs must be >= 0 (inf where unreachable), never negative or NaN"
        )
    if values[goal] != 0:
        raise ValueError(
            f"solver {name} returned cost {values[goal]!r} at its own goal cell (row {row}, col {col}); "
            f"the cost-to-go at the goal must be 0"
        )
    return values


def solve_all_pairs(
    grid: OccupancyGrid,
    solver: Solver = "dijkstra",
    connectivity: int = 8,
    max_table_entries: int = DEFAULT_MAX_TABLE_ENTRIES,
) -> np.ndarray:
    """Shortest-path costs between all free cells, float64 ``[n_free, n_free]``.

    Entry ``[g, p]`` is the cost-to-go from free cell ``p`` to goal cell ``g`` (world units, ``inf``
    when unreachable). Built-in solvers work on an undirected graph, so the table is symmetric.

    Raises:
        ValueError: ``n_free ** 2 > max_table_entries`` (the table would not fit), bad solver output.
    """
    solver = _check_solver(solver)
    n = grid.n_free
    if n * n > max_table_entries:
        raise ValueError(
            f"the lambda table would hold n_free^2 = {n}^2 = {n * n:.3g} entries (grid {grid.shape[0]} x "
            f"{grid.shape[1]} at resolution {grid.resolution}), more than max_table_entries = "
            f"{max_table_entries:.3g}; pass a coarser resolution or a larger max_table_entries"
        )
    graph = grid_graph(grid, connectivity)
    if solver == "dijkstra":
        return csgraph.dijkstra(graph, directed=True)
    if solver == "bfs":
        return csgraph.dijkstra(graph, directed=True, unweighted=True) * grid.resolution
    return np.stack([_user_field(solver, grid, g) for g in range(n)])


def check_floor(floor) -> float:
    """``floor`` (lambda at the largest cost) as a float in ``[0, 1)``, or a ``ValueError`` naming it."""
    if isinstance(floor, bool) or not isinstance(floor, (int, float)) or not 0.0 <= floor < 1.0:
        raise ValueError(f"lambda floor must be a float in [0, 1) (0.5 is Algorithm 2), got {floor!r}")
    return float(floor)


def normalise_costs(cost: np.ndarray, floor: float = 0.5) -> tuple[np.ndarray, float]:
    """Lambda from path costs: ``1 - (1 - floor) c / C_max`` (module docstring), float64 like ``cost``.

    Returns ``(lambda, C_max)``; unreachable entries (``inf``) take ``c = C_max``.
    """
    finite = np.isfinite(cost)
    c_max = float(cost[finite].max()) if finite.any() else 0.0
    return lambda_of_cost(cost, c_max, floor), c_max


def lambda_of_cost(cost: np.ndarray, c_max: float, floor: float = 0.5) -> np.ndarray:
    """``lambda = 1 - (1 - floor) c / C_max`` elementwise (``floor = 1/2``: ``1 - c / (2 C_max)``,
    Algorithm 2), ``c = C_max`` where ``cost`` is inf."""
    floor = check_floor(floor)
    cost = np.asarray(cost, dtype=np.float64)
    if c_max == 0.0:
        return np.ones_like(cost)
    return 1.0 - (1.0 - floor) * np.where(np.isfinite(cost), cost, c_max) / c_max


# ------------------------------------------------------------------ route checks
def _segment_hits_box(p, q, box) -> bool:
    """Whether the segment ``p -> q`` meets the open box ``(x0, y0, x1, y1)`` (slab method)."""
    t0, t1 = 0.0, 1.0
    for axis in (0, 1):
        d = q[axis] - p[axis]
        lo, hi = box[axis], box[axis + 2]
        if abs(d) < 1e-15:
            if not lo < p[axis] < hi:
                return False
            continue
        a, b = (lo - p[axis]) / d, (hi - p[axis]) / d
        t0, t1 = max(t0, min(a, b)), min(t1, max(a, b))
    return t0 < t1


def _explain_gap(scenario: Scenario, grid: OccupancyGrid, cell_a: int, cell_b: int) -> str:
    """Name the walls (or blocked cells) on the straight line between two free cells (flat indices)."""
    nx = grid.shape[1]
    p = grid.centre(*divmod(cell_a, nx))
    q = grid.centre(*divmod(cell_b, nx))
    walls = [
        f"wall {w} {tuple(round(v, 4) for v in box)}"
        for w, box in enumerate(scenario.wall_boxes) if _segment_hits_box(p, q, box)
    ]
    if walls:
        return "the straight line between them crosses " + ", ".join(walls)
    steps = max(2, int(np.ceil(4 * np.linalg.norm(q - p) / grid.resolution)))
    rows, cols = grid.cell_of(p + np.linspace(0.0, 1.0, steps)[:, None] * (q - p))
    flat = np.unique(rows * nx + cols)
    blocked = [grid.describe_cell(*divmod(int(f), nx)) for f in flat if not grid.free.reshape(-1)[f]]
    if blocked:
        return ("no wall box crosses the straight line between them, but these cells on it are blocked "
                "(covered by the walls inflated by the agent radius): " + "; ".join(blocked[:5]))
    return "no wall box crosses the straight line between them"


def check_routes(scenario: Scenario, grid: OccupancyGrid, cost: np.ndarray, connectivity: int = 8) -> None:
    """Check that every route's spawn and goal cells are free and that each goal cell is reachable.

    The cells of an area are the grid cells that the region of agent centres drawn from it (its
    boxes shrunk by the agent radius) meets in positive area. With :func:`~.grid.rasterise` such
    cells are always free for a valid :class:`Scenario` (which keeps areas out of the inflated
    walls); the first check guards grids built otherwise.

    Raises:
        ValueError: naming the route, the blocked cell, or the unreachable pair of cells (world
            coordinates and grid index) and the wall(s) between them.
    """
    r = float(scenario.agent_radius)
    nx = grid.shape[1]
    where = f"scenario {scenario.name!r} on the {grid.shape[0]} x {nx} grid at resolution {grid.resolution}"
    for route in scenario.routes:
        cells = {}
        for kind in ("spawn", "goal"):
            flat = []
            for box in getattr(route, kind):
                rows, cols = grid.cells_meeting((box[0] + r, box[1] + r, box[2] - r, box[3] - r))
                blocked = ~grid.free[rows, cols]
                if blocked.any():
                    row, col = rows[blocked][0], cols[blocked][0]
                    raise ValueError(
                        f"{where}: route {route.name!r} has a blocked {kind} cell: "
                        f"{grid.describe_cell(row, col)} "
                        f"(in {kind} area box {box}) is blocked; {kind} cells must be free"
                    )
                flat.append(rows * nx + cols)
            cells[kind] = np.unique(np.concatenate(flat))
        goal_idx, spawn_idx = grid.free_index[cells["goal"]], grid.free_index[cells["spawn"]]
        reach = np.isfinite(cost[np.ix_(goal_idx, spawn_idx)])
        if not reach.all():
            g, s = np.argwhere(~reach)[0]
            ga, sa = int(cells["goal"][g]), int(cells["spawn"][s])
            raise ValueError(
                f"{where}: route {route.name!r} has an unreachable goal: "
                f"goal {grid.describe_cell(*divmod(ga, nx))} "
                f"cannot be reached from spawn {grid.describe_cell(*divmod(sa, nx))} "
                f"on the {connectivity}-connected grid; {_explain_gap(scenario, grid, sa, ga)}. "
                f"No passage between them is wider than an agent's diameter {2 * r}: "
                f"widen one (the grid keeps every passage an agent fits through open)"
            )


# ----------------------------------------------------------------- the field
def _fitting_resolution(scenario: Scenario, grid: OccupancyGrid, limit: int) -> float | None:
    """The finest resolution (two significant digits) coarser than ``grid``'s whose table holds at most
    ``limit`` entries (``None`` if none below the map's size does): ``n_free`` grows about as ``1 / h^2``."""
    guess = grid.resolution * (grid.n_free ** 2 / max(limit, 1)) ** 0.25
    for _ in range(60):
        step = 10.0 ** (math.floor(math.log10(guess)) - 1)
        guess = float(f"{math.ceil(guess / step - 1e-9) * step:.2g}")
        try:
            if rasterise(scenario, guess).n_free ** 2 <= limit:
                return guess
        except ValueError:  # coarser than the map
            return None
        guess *= 1.05
    return None


def _solve(layout: Scenario | WallMap, resolution, connectivity: int, solver: Solver, max_table_entries: int,
           floor: float):
    """``(grid, cost, lambda_table, C_max)`` of a layout; the work :class:`LambdaField` caches."""
    grid = rasterise(layout, resolution)
    n = grid.n_free
    if n * n > max_table_entries:
        fit = _fitting_resolution(layout, grid, max_table_entries)
        table = (f"the lambda table would hold n_free^2 = {n}^2 = {n * n:.3g} entries "
                 f"(grid {grid.shape[0]} x {grid.shape[1]} at resolution {grid.resolution}), more than")
        fits = f"{fit} or coarser fits" if fit is not None else "no grid of this map fits"
        raise ResolutionError(
            f"scenario {layout.name!r}: {table} max_table_entries = {max_table_entries:.3g}; pass a coarser "
            f"resolution= to AStarLambda / LambdaField ({fits}; make_env(..., lambda_kwargs={{'resolution': "
            f"{fit or 'h'}}})), or a larger max_table_entries= (8 bytes per entry while the table is "
            "computed)",
            f"{table} the {max_table_entries:.3g} allowed; {fits}")
    cost = solve_all_pairs(grid, solver, connectivity, max_table_entries)
    if isinstance(layout, Scenario):  # a WallMap has no routes to check
        check_routes(layout, grid, cost, connectivity)
    lam, c_max = normalise_costs(cost, floor)
    cost.setflags(write=False)  # shared by every LambdaField of the layout (the cache below)
    return grid, cost, lam.astype(np.float32), c_max


#: the last few layouts' tables: an env, its lambda transform, the evaluation env and the figures of one run
#: (or the runs of one sweep process) compute each table once
_cached_solve = functools.lru_cache(maxsize=4)(_solve)


def clear_field_cache() -> None:
    """Forget the cached lambda tables (:class:`LambdaField` computes each layout's table once)."""
    _cached_solve.cache_clear()


def _solved(scenario: Scenario | WallMap, resolution, connectivity: int, solver: Solver,
            max_table_entries: int, floor: float):
    """:func:`_solve`, cached on what the table depends on: the scenario with its agent count, episode
    length and reward weights left out (they change no cost), and the lambda options."""
    layout = scenario if isinstance(scenario, WallMap) else dataclasses.replace(
        scenario, n_agents=1, max_steps=1, reward=RewardWeights(), goal_radius=0.1)
    key = (layout, resolution, connectivity, solver, max_table_entries, floor)
    try:
        hash(key)
    except TypeError:  # an unhashable solver or resolution: computed (or refused) without the cache
        return _solve(*key)
    return _cached_solve(*key)


class LambdaField:
    """Everything lambda needs for one scenario, precomputed once (numpy, CPU). The tables are shared: a
    second field of the same layout (bounds, walls, agent radius, routes) and options reuses the first's
    grid, ``cost`` (read-only) and ``lambda_table`` (the last 4 are kept; :func:`clear_field_cache`).

    Args:
        scenario: the layout: a :class:`~torchrl_damac.envs.Scenario` (rasterised as its
            :class:`~torchrl_damac.domain.walls.WallMap`, its routes checked) or a ``WallMap`` (any
            environment's walls; no routes to check).
        resolution: cell side in world units; ``None``: ``scenario.cell_size``.
        connectivity: 8 (default; diagonals of cost ``sqrt(2) h``, no corner cutting) or 4.
        solver: ``"dijkstra"``, ``"bfs"`` or a callable (module docstring).
        max_table_entries: refuse grids whose ``n_free ** 2`` table would be larger.
        floor: lambda at the largest cost, in ``[0, 1)``; 1/2 (default) is Algorithm 2.

    Attributes:
        grid: the :class:`OccupancyGrid`.
        cost: float64 ``[n_free, n_free]``, ``cost[g, p]`` = path cost from cell ``p`` to goal cell ``g``.
        lambda_table: float32 ``[n_free, n_free]``, :func:`normalise_costs` of ``cost``.
        c_max: the largest finite cost ``C_max``.

    Raises:
        ValueError: bad resolution, connectivity or solver output; blocked spawn/goal cells; a goal
            unreachable from its spawn area (see :func:`check_routes`).
    """

    def __init__(
        self,
        scenario: Scenario | WallMap,
        resolution: float | None = None,
        connectivity: int = 8,
        solver: Solver = "dijkstra",
        max_table_entries: int = DEFAULT_MAX_TABLE_ENTRIES,
        floor: float = 0.5,
    ):
        self.scenario = scenario
        self.floor = check_floor(floor)
        self.connectivity = _check_connectivity(connectivity)
        self.solver = _check_solver(solver)
        self.grid, self.cost, self.lambda_table, self.c_max = _solved(
            scenario, resolution, self.connectivity, self.solver, max_table_entries, self.floor)

    def free_index_of(self, xy) -> np.ndarray:
        """Free index ``[...]`` of the cell holding each point ``xy [..., 2]`` (nearest free cell if
        blocked)."""
        row, col = self.grid.cell_of(xy)
        return self.grid.nearest_free[row * self.grid.shape[1] + col]

    def cost_grid(self, goal_xy) -> np.ndarray:
        """Cost-to-go ``[ny, nx]`` from every cell to the goal cell of point ``goal_xy``; NaN at blocked
        cells."""
        out = np.full(self.grid.free.size, np.nan)
        out[self.grid.free_cells] = self.cost[int(self.free_index_of(goal_xy))]
        return out.reshape(self.grid.shape)

    def lambda_grid(self, goal_xy) -> np.ndarray:
        """Lambda ``[ny, nx]`` (float64) over the map for the goal at ``goal_xy``; NaN at blocked cells."""
        cost = self.cost_grid(goal_xy)
        blocked = np.isnan(cost)
        return np.where(blocked, np.nan, lambda_of_cost(np.where(blocked, 0.0, cost), self.c_max, self.floor))

    def path(self, start_xy, goal_xy) -> np.ndarray:
        """A shortest path from the cell of ``start_xy`` to the cell of ``goal_xy``: cell centres ``[L, 2]``.

        Built-in solvers follow scipy's predecessor tree of a Dijkstra from the goal (one of the
        shortest paths, "the path returned by A*"); a user solver's field is descended greedily
        (to the neighbour of lowest cost, which must be strictly lower).

        Raises:
            ValueError: the goal cannot be reached from the start.
        """
        start, goal = int(self.free_index_of(start_xy)), int(self.free_index_of(goal_xy))
        if not np.isfinite(self.cost[goal, start]):
            raise ValueError(f"no path on the grid from {tuple(start_xy)} to {tuple(goal_xy)}")
        graph = grid_graph(self.grid, self.connectivity)
        nodes = [start]
        if isinstance(self.solver, str):
            _, pred = csgraph.dijkstra(
                graph, directed=True, indices=goal, return_predecessors=True, unweighted=self.solver == "bfs")
            while nodes[-1] != goal:
                nodes.append(int(pred[nodes[-1]]))
        else:
            while nodes[-1] != goal:
                here = nodes[-1]
                neighbours = graph.indices[graph.indptr[here]:graph.indptr[here + 1]]
                best = int(neighbours[np.argmin(self.cost[goal, neighbours])])
                if not self.cost[goal, best] < self.cost[goal, here]:
                    raise ValueError(
                        f"the solver's field has a local minimum at free cell {here}; no descent path"
                    )
                nodes.append(best)
        flat = self.grid.free_cells[np.asarray(nodes)]
        return self.grid.centre(*np.divmod(flat, self.grid.shape[1]))


class GridIndex(NamedTuple):
    """What maps world points to free cells: the grid's geometry and its nearest-free table (a tensor).

    Attributes:
        x0, y0: world coordinates of the grid's lower-left corner.
        resolution: cell side ``h``.
        nx, ny: columns and rows.
        nearest_free: ``[ny * nx]`` int64, flat cell index -> free index of the nearest free cell.
    """

    x0: float
    y0: float
    resolution: float
    nx: int
    ny: int
    nearest_free: torch.Tensor

    @classmethod
    def from_grid(cls, grid: OccupancyGrid, device=None) -> "GridIndex":
        ny, nx = grid.shape
        nearest = torch.as_tensor(grid.nearest_free, dtype=torch.int64, device=device)
        return cls(grid.origin[0], grid.origin[1], grid.resolution, nx, ny, nearest)

    def free_index(self, xy: torch.Tensor) -> torch.Tensor:
        """Free index ``[prod(*B, n)]`` of the cells holding points ``xy [*B, n, 2]`` (Algorithm 2, line 3).

        Truncation toward zero equals floor here, as negative values are clamped to 0 either way;
        one scalar clamp per coordinate rather than one clamp with tensor bounds, which reads two more
        broadcast operands per element.
        """
        col = xy[..., 0].sub(self.x0).div_(self.resolution).long().clamp_(0, self.nx - 1)
        row = xy[..., 1].sub(self.y0).div_(self.resolution).long().clamp_(0, self.ny - 1)
        return self.nearest_free.index_select(0, row.mul_(self.nx).add_(col).reshape(-1))


def lookup_lambda(position: torch.Tensor, goal: torch.Tensor, lambda_table: torch.Tensor, index: GridIndex):
    """Batched lambda lookup: a few elementwise ops and one gather, no loop over environments or agents.

    Args:
        position, goal: world coordinates ``[*B, n, 2]`` (any leading shape), on ``index``'s device.
        lambda_table: ``[n_free, n_free]``, entry ``[g, p]`` = lambda at cell ``p`` for goal cell ``g``.
        index: the grid's :class:`GridIndex`.

    Returns:
        ``[*B, n]`` lambda of each agent's cell for its goal's cell, in ``lambda_table``'s dtype.
    """
    flat = index.free_index(goal).mul_(lambda_table.shape[-1]).add_(index.free_index(position))
    return lambda_table.reshape(-1).index_select(0, flat).view(position.shape[:-1])
