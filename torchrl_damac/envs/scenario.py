"""Scenarios as data: layout, spawn and goal rules, and reward weights.

A :class:`Scenario` is an immutable value that both the physics (:mod:`torchrl_damac.envs.physics`)
and the domain knowledge (:mod:`torchrl_damac.domain`) read, so a new map is a new value, never new
code. Scenarios are built either from explicit boxes or from a small ASCII map
(:meth:`Scenario.from_ascii`); the paper's two maps live in ``envs/maps/*.txt`` and are loaded by
:func:`get_scenario`.

Geometry conventions (world units, MPE scale):

* ``bounds`` is ``(x_min, y_min, x_max, y_max)``; the world outside it is solid.
* ``walls`` is a float tensor ``[W, 4]`` of axis-aligned boxes ``(x_min, y_min, x_max, y_max)``.
* An *area* is a tuple of boxes. Agent centres are sampled uniformly (by area) over an area's boxes
  shrunk by ``agent_radius``, so a spawned disk never overlaps a wall.
* A *route* is a pair ``(spawn_area, goal_area)``. At every reset each agent draws one route
  uniformly at random, its start from the route's spawn area and its goal from its goal area.
  Crossing Corridor has two routes (left to right and right to left), Bottleneck one (top to bottom).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from importlib import resources
from typing import Mapping, Sequence

import torch

Box = tuple[float, float, float, float]

__all__ = ["Box", "RewardWeights", "Route", "Scenario", "get_scenario", "SCENARIOS"]


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the three reward clauses (paper section V-A), per agent i and step t.

    ``r_i = - distance * ||p_i - g_i|| - collision * #{j != i : ||p_i - p_j|| < 2 r}
    + at_goal * #{j : ||p_j - g_j|| < goal_radius}``

    The last clause is global: every agent receives it for every agent that is at its goal.
    """

    distance: float = 0.1
    collision: float = 1.0
    at_goal: float = 1.0

    def __post_init__(self):
        for name in ("distance", "collision", "at_goal"):
            value = getattr(self, name)
            if not value >= 0:
                raise ValueError(f"RewardWeights.{name} must be >= 0, got {value!r}")


@dataclass(frozen=True)
class Route:
    """Where an agent may start and where its goal lies: two areas (tuples of boxes)."""

    spawn: tuple[Box, ...]
    goal: tuple[Box, ...]
    name: str = ""


def _as_box(box: Sequence[float]) -> Box:
    if len(box) != 4:
        raise ValueError(f"a box is (x_min, y_min, x_max, y_max), got {tuple(box)!r}")
    x0, y0, x1, y1 = (float(v) for v in box)
    if not (x1 > x0 and y1 > y0):
        raise ValueError(f"a box needs x_max > x_min and y_max > y_min, got {(x0, y0, x1, y1)!r}")
    return (x0, y0, x1, y1)


def _overlap(a: Box, b: Box) -> bool:
    """Open-interval overlap of two boxes (touching edges do not overlap)."""
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def _inflate(box: Box, r: float) -> Box:
    return (box[0] - r, box[1] - r, box[2] + r, box[3] + r)


def _shrink(box: Box, r: float) -> Box:
    return (box[0] + r, box[1] + r, box[2] - r, box[3] - r)


def _union_area(boxes) -> float:
    """Area of the union of axis-aligned boxes (overlaps counted once), on the grid of their edges."""
    boxes = list(boxes)
    xs = sorted({v for b in boxes for v in (b[0], b[2])})
    ys = sorted({v for b in boxes for v in (b[1], b[3])})
    area = 0.0
    for x0, x1 in zip(xs, xs[1:]):
        for y0, y1 in zip(ys, ys[1:]):
            if any(b[0] <= x0 and x1 <= b[2] and b[1] <= y0 and y1 <= b[3] for b in boxes):
                area += (x1 - x0) * (y1 - y0)
    return area


@dataclass(frozen=True)
class Scenario:
    """A navigation layout with its episode rules.

    Args:
        name: identifier, e.g. ``"bottleneck"``.
        bounds: world box ``(x_min, y_min, x_max, y_max)``; outside is solid.
        wall_boxes: axis-aligned wall boxes (see :attr:`walls` for the tensor view).
        n_agents: number of agents.
        agent_radius: radius of every agent's disk (MPE ``size``).
        routes: spawn/goal rules, one :class:`Route` per choice an agent can draw.
        max_steps: episode length; reaching it is ``truncated``, never ``terminated``.
        goal_radius: an agent is *at its goal* when its centre is closer than this to the goal.
        reward: the reward weights.
        cell_size: the natural grid of the layout (an ASCII map's cell); the default resolution of
            the coarse grid used for lambda.
    """

    name: str
    bounds: Box
    wall_boxes: tuple[Box, ...]
    n_agents: int
    agent_radius: float
    routes: tuple[Route, ...]
    max_steps: int
    goal_radius: float = 0.1
    reward: RewardWeights = field(default_factory=RewardWeights)
    cell_size: float = 0.25

    def __post_init__(self):
        object.__setattr__(self, "bounds", _as_box(self.bounds))
        object.__setattr__(self, "wall_boxes", tuple(_as_box(b) for b in self.wall_boxes))
        if int(self.n_agents) != self.n_agents or self.n_agents < 1:
            raise ValueError(f"n_agents must be an integer >= 1, got {self.n_agents!r}")
        if int(self.max_steps) != self.max_steps or self.max_steps < 1:
            raise ValueError(f"max_steps must be an integer >= 1, got {self.max_steps!r}")
        for name in ("agent_radius", "goal_radius", "cell_size"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        if not self.routes:
            raise ValueError(f"scenario {self.name!r} needs at least one route (spawn area, goal area)")
        routes = []
        for k, route in enumerate(self.routes):
            if not isinstance(route, Route):
                route = Route(*route)
            route = Route(
                spawn=tuple(_as_box(b) for b in route.spawn),
                goal=tuple(_as_box(b) for b in route.goal),
                name=route.name or f"route{k}",
            )
            routes.append(route)
            for kind in ("spawn", "goal"):
                area = getattr(route, kind)
                if not area:
                    raise ValueError(f"route {route.name!r}: the {kind} area has no box")
                for box in area:
                    self._check_area_box(route.name, kind, box)
        object.__setattr__(self, "routes", tuple(routes))

    def _check_area_box(self, route: str, kind: str, box: Box) -> None:
        r = self.agent_radius
        centres = _shrink(box, r)
        where = f"route {route!r}: {kind} area box {box}"
        if not (centres[2] >= centres[0] and centres[3] >= centres[1]):
            raise ValueError(f"{where} is smaller than an agent (radius {r}); boxes need sides >= {2 * r}")
        b = self.bounds
        if not (centres[0] >= b[0] + r - 1e-9 and centres[1] >= b[1] + r - 1e-9
                and centres[2] <= b[2] - r + 1e-9 and centres[3] <= b[3] - r + 1e-9):
            raise ValueError(f"{where} reaches outside the world bounds {b}")
        for w, wall in enumerate(self.wall_boxes):
            if _overlap(centres, _inflate(wall, r)) or _overlap(box, wall):
                raise ValueError(
                    f"{where} lies inside wall {w} {wall} (agents of radius {r} placed there would "
                    f"overlap it); move the area or the wall"
                )

    # ------------------------------------------------------------------ views
    @property
    def walls(self) -> torch.Tensor:
        """Wall boxes as a float32 tensor ``[W, 4]`` of ``(x_min, y_min, x_max, y_max)``."""
        return torch.tensor(self.wall_boxes, dtype=torch.float32).reshape(-1, 4)

    @property
    def solid_boxes(self) -> torch.Tensor:
        """Walls plus four boxes that close the world at its bounds, ``[W + 4, 4]`` float32."""
        x0, y0, x1, y1 = self.bounds
        pad = max(x1 - x0, y1 - y0)
        frame = [
            (x0 - pad, y0 - pad, x0, y1 + pad),
            (x1, y0 - pad, x1 + pad, y1 + pad),
            (x0 - pad, y0 - pad, x1 + pad, y0),
            (x0 - pad, y1, x1 + pad, y1 + pad),
        ]
        return torch.tensor(list(self.wall_boxes) + frame, dtype=torch.float32).reshape(-1, 4)

    @property
    def size(self) -> tuple[float, float]:
        """World width and height."""
        return (self.bounds[2] - self.bounds[0], self.bounds[3] - self.bounds[1])

    #: the share of the spawn areas that separately drawn starts may cover: redrawing overlapping starts
    #: (``NavigationWorld.sample_episode``, 1000 rounds) began to fail near 0.37 on bottleneck (one box)
    #: and near 0.3 on crossing_corridor (two routes that split the agents at random); a quarter is below both
    SPAWN_COVERAGE = 0.25

    def spawn_area(self) -> float:
        """The area of the union of every route's spawn boxes (world units squared)."""
        return _union_area({box for route in self.routes for box in route.spawn})

    def spawn_capacity(self) -> int:
        """How many agents separate random starts fit: discs of ``agent_radius`` covering at most
        :attr:`SPAWN_COVERAGE` of :meth:`spawn_area`."""
        import math

        return int(self.SPAWN_COVERAGE * self.spawn_area() / (math.pi * self.agent_radius ** 2))

    def replace(self, **changes) -> "Scenario":
        """A copy with some fields changed (``n_agents``, ``max_steps``, ``reward``, ...)."""
        if "reward" in changes and isinstance(changes["reward"], Mapping):
            changes["reward"] = dataclasses.replace(self.reward, **changes["reward"])
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------- ASCII maps
    @classmethod
    def from_ascii(
        cls,
        name: str,
        rows: str | Sequence[str],
        *,
        routes: Sequence[tuple[str, str]],
        cell_size: float = 0.25,
        origin: tuple[float, float] | None = None,
        wall_char: str = "#",
        **kwargs,
    ) -> "Scenario":
        """Build a scenario from a small ASCII map.

        Each character is one square cell of side ``cell_size``: ``wall_char`` is a wall, ``.`` free,
        and any letter a free cell belonging to the *area* of that letter. ``routes`` pairs area
        letters as ``(spawn_letter, goal_letter)``. The first row is the top of the world. By default
        the map is centred on the origin.

        Example::

            Scenario.from_ascii("room", '''
                ######
                #SS..#
                #..GG#
                ######''', routes=[("S", "G")], n_agents=2, agent_radius=0.075, max_steps=50)
        """
        fields = {f.name for f in dataclasses.fields(cls)} - {"name", "bounds", "wall_boxes", "routes", "cell_size"}
        unknown = sorted(set(kwargs) - fields)
        if unknown:
            raise ValueError(f"Scenario.from_ascii({name!r}, ...): unknown option(s) {unknown}; allowed are {sorted(fields)}")
        missing = [k for k in ("n_agents", "agent_radius", "max_steps") if k not in kwargs]
        if missing:
            raise ValueError(
                f"Scenario.from_ascii({name!r}, ...) needs {missing} as keyword arguments "
                "(e.g. n_agents=2, agent_radius=0.075, max_steps=100)"
            )
        if isinstance(rows, str):
            rows = [line.strip() for line in rows.strip("\n").splitlines()]
            rows = [line for line in rows if line]
        rows = list(rows)
        if not rows:
            raise ValueError(f"ASCII map {name!r} is empty")
        widths = {len(r) for r in rows}
        if len(widths) != 1:
            lengths = [len(r) for r in rows]
            raise ValueError(f"ASCII map {name!r} has rows of unequal length {lengths}; all rows must be equal")
        allowed = set(wall_char) | {"."}
        for y, row in enumerate(rows):
            for x, ch in enumerate(row):
                if ch not in allowed and not ch.isalpha():
                    raise ValueError(
                        f"ASCII map {name!r}: unknown character {ch!r} at row {y}, column {x}; "
                        f"allowed are {wall_char!r} (wall), '.' (free) and letters (named free areas)"
                    )
        n_rows, n_cols = len(rows), widths.pop()
        if all(ch == wall_char for row in rows for ch in row):
            raise ValueError(f"ASCII map {name!r} has no free cell")
        c = float(cell_size)
        if not 0 < c < float("inf"):  # NaN too
            raise ValueError(f"Scenario.from_ascii({name!r}, ...): cell_size={cell_size!r} is not allowed: "
                             "the side of one map character must be a finite number > 0 (world units)")
        if origin is None:
            origin = (-n_cols * c / 2, -n_rows * c / 2)
        ox, oy = origin

        def cell_box(row: int, col: int, n_right: int = 1, n_down: int = 1) -> Box:
            # row 0 is the top of the map
            return (ox + col * c, oy + (n_rows - row - n_down) * c, ox + (col + n_right) * c, oy + (n_rows - row) * c)

        walls = [cell_box(r, c0, w, h) for r, c0, w, h in _merge_cells(rows, {wall_char})]
        letters = {ch for row in rows for ch in row if ch.isalpha()}
        areas = {ch: tuple(cell_box(r, c0, w, h) for r, c0, w, h in _merge_cells(rows, {ch})) for ch in letters}
        built = []
        for spawn, goal in routes:
            for letter in (spawn, goal):
                if letter not in areas:
                    raise ValueError(
                        f"ASCII map {name!r}: route {(spawn, goal)!r} names area {letter!r}, "
                        f"but the map has areas {sorted(areas)}"
                    )
            built.append(Route(areas[spawn], areas[goal], name=f"{spawn}->{goal}"))
        bounds = (ox, oy, ox + n_cols * c, oy + n_rows * c)
        return cls(name=name, bounds=bounds, wall_boxes=tuple(walls), routes=tuple(built), cell_size=c, **kwargs)


def _merge_cells(rows: Sequence[str], chars: set[str]) -> list[tuple[int, int, int, int]]:
    """Cover the cells whose character is in ``chars`` with few rectangles.

    Horizontal runs of each row are merged with identical runs in the rows below. Returns
    ``(row, col, width, height)`` tuples in cells, rows counted from the top.
    """
    runs_by_row = []
    for row in rows:
        runs, col = [], 0
        while col < len(row):
            if row[col] in chars:
                start = col
                while col < len(row) and row[col] in chars:
                    col += 1
                runs.append((start, col - start))
            else:
                col += 1
        runs_by_row.append(runs)
    rects, used = [], set()
    for r, runs in enumerate(runs_by_row):
        for run in runs:
            if (r, run) in used:
                continue
            height = 1
            while r + height < len(rows) and run in runs_by_row[r + height]:
                used.add((r + height, run))
                height += 1
            rects.append((r, run[0], run[1], height))
    return rects


def _read_map(filename: str) -> str:
    return resources.files("torchrl_damac.envs").joinpath("maps", filename).read_text()


def _crossing_corridor(**overrides) -> Scenario:
    kwargs = dict(n_agents=6, agent_radius=0.075, max_steps=400, goal_radius=0.1)
    kwargs.update(overrides)
    return Scenario.from_ascii(
        "crossing_corridor", _read_map("crossing_corridor.txt"), routes=[("L", "R"), ("R", "L")],
        cell_size=0.25, **kwargs,
    )


def _bottleneck(**overrides) -> Scenario:
    kwargs = dict(n_agents=3, agent_radius=0.075, max_steps=200, goal_radius=0.1)
    kwargs.update(overrides)
    return Scenario.from_ascii(
        "bottleneck", _read_map("bottleneck.txt"), routes=[("S", "G")], cell_size=0.25, **kwargs,
    )


def _open_room(**overrides) -> Scenario:
    """Not from the paper: one agent crossing an empty room, a quick sanity check for learners."""
    kwargs = dict(n_agents=1, agent_radius=0.075, max_steps=25, goal_radius=0.1)
    kwargs.update(overrides)
    return Scenario.from_ascii("open_room", _read_map("open_room.txt"), routes=[("S", "G")], cell_size=0.25, **kwargs)


SCENARIOS = {"crossing_corridor": _crossing_corridor, "bottleneck": _bottleneck, "open_room": _open_room}


def get_scenario(scenario: "str | Scenario", **overrides) -> Scenario:
    """Return a :class:`Scenario` by name (``"crossing_corridor"``, ``"bottleneck"``) or pass one through.

    ``overrides`` replace scenario fields (``n_agents=4``, ``max_steps=100``, ``reward={"distance": 0.5}``).
    """
    if isinstance(scenario, Scenario):
        return scenario.replace(**overrides) if overrides else scenario
    if not isinstance(scenario, str) or scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; known scenarios are {sorted(SCENARIOS)}")
    fields = {f.name for f in dataclasses.fields(Scenario)}
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise ValueError(f"unknown scenario option(s) {unknown}; allowed are {sorted(fields - {'name'})}")
    if isinstance(overrides.get("reward"), Mapping):
        overrides["reward"] = RewardWeights(**overrides["reward"])
    return SCENARIOS[scenario](**overrides)
