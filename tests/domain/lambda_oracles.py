"""Independent references for the lambda tests (networkx, plain Python; loops are fine here).

Everything here works from the ASCII characters of a map, not from the package's rasteriser: at
the default resolution the grid *is* the map (a '#' is blocked, anything else free), so these
oracles share no code with :mod:`torchrl_damac.domain`.
"""
from __future__ import annotations

import math
from importlib import resources

import networkx as nx
import numpy as np

from torchrl_damac import Scenario

H = 0.25  # the ASCII cell side used by every test map
RADIUS = 0.075


def ascii_rows(name) -> list[str]:
    """The rows of a packaged paper map, row 0 = top (its header lines, which start with '# ', left out)."""
    text = resources.files("torchrl_damac.envs").joinpath("maps", f"{name}.txt").read_text()
    return [line.strip() for line in text.strip().splitlines() if line.strip() and not line.startswith("# ")]


def ascii_scenario(rows, routes=(("S", "G"),), n_agents=2, **kw) -> Scenario:
    return Scenario.from_ascii("test_map", list(rows), routes=list(routes), cell_size=H, n_agents=n_agents,
                               agent_radius=RADIUS, max_steps=kw.pop("max_steps", 20), **kw)


def free_cells(rows) -> set[tuple[int, int]]:
    """ASCII ``(r, c)`` (row 0 = top) of every non-wall character."""
    return {(r, c) for r, row in enumerate(rows) for c, ch in enumerate(row) if ch != "#"}


def reference_graph(rows, connectivity=8, h=H) -> nx.Graph:
    """The documented grid graph built by hand.

    Weights: h per orthogonal move, h*sqrt(2) per diagonal without corner cutting.
    """
    free = free_cells(rows)
    graph = nx.Graph()
    graph.add_nodes_from(free)
    for r, c in free:
        for dr, dc in ((0, 1), (1, 0)):
            if (r + dr, c + dc) in free:
                graph.add_edge((r, c), (r + dr, c + dc), weight=h)
        if connectivity == 8:
            for dr, dc in ((1, 1), (1, -1)):
                if {(r + dr, c + dc), (r + dr, c), (r, c + dc)} <= free:
                    graph.add_edge((r, c), (r + dr, c + dc), weight=h * math.sqrt(2))
    return graph


def reference_lambda(rows, connectivity=8):
    """``lam(pos_cell, goal_cell)`` with lambda = 1 - c / (2 C_max), c = C_max where unreachable;
    and C_max."""
    dist = dict(nx.all_pairs_dijkstra_path_length(reference_graph(rows, connectivity)))
    c_max = max(d for row in dist.values() for d in row.values())

    def lam(pos_cell, goal_cell):
        c = dist[goal_cell].get(pos_cell, c_max)
        return 1.0 - c / (2.0 * c_max) if c_max > 0 else 1.0

    return lam, c_max, dist


def point_in(rows, r, c, u=0.5, v=0.5, h=H) -> tuple[float, float]:
    """World point at fraction ``(u, v)`` of ASCII cell ``(r, c)`` for a map centred on the origin."""
    n_rows, n_cols = len(rows), len(rows[0])
    return (-n_cols * h / 2 + (c + u) * h, -n_rows * h / 2 + (n_rows - 1 - r + v) * h)


def cell_at(rows, x, y, h=H) -> tuple[int, int]:
    """ASCII cell ``(r, c)`` of world point ``(x, y)``, clamped to the map."""
    n_rows, n_cols = len(rows), len(rows[0])
    c = min(max(math.floor((x + n_cols * h / 2) / h), 0), n_cols - 1)
    r_up = min(max(math.floor((y + n_rows * h / 2) / h), 0), n_rows - 1)
    return n_rows - 1 - r_up, c


def nearest_free_cells(rows, cell, h=H) -> set[tuple[int, int]]:
    """All free cells at the smallest centre distance from ``cell`` (itself if free): brute force."""
    free = free_cells(rows)
    if cell in free:
        return {cell}
    d = {f: (f[0] - cell[0]) ** 2 + (f[1] - cell[1]) ** 2 for f in free}
    best = min(d.values())
    return {f for f, v in d.items() if v == best}


def random_map(rng: np.random.Generator, wall_prob=0.3) -> list[str]:
    """A random ASCII map with a wall border, random inner walls, one 'S' and one 'G' cell."""
    while True:
        n_rows, n_cols = rng.integers(5, 10), rng.integers(5, 11)
        grid = np.where(rng.random((n_rows, n_cols)) < wall_prob, "#", ".")
        grid[0, :] = grid[-1, :] = "#"
        grid[:, 0] = grid[:, -1] = "#"
        free = np.argwhere(grid == ".")
        if len(free) < 3:
            continue
        s, g = rng.choice(len(free), 2, replace=False)
        grid[tuple(free[s])], grid[tuple(free[g])] = "S", "G"
        return ["".join(row) for row in grid]
