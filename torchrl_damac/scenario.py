"""Scenarios as data, and the map files they are read from.

This is a leaf module: it imports nothing else of the package, so both the physics
(:mod:`torchrl_damac.envs`) and the domain knowledge (:mod:`torchrl_damac.domain`) build on it.

A :class:`Scenario` is an immutable value that both of them read, so a new map is a new value, never new
code. Scenarios are built from explicit boxes, from a small ASCII map (:meth:`Scenario.from_ascii`) or
from a *map file*: an ASCII map below a header of settings (:meth:`Scenario.from_file`). The map files in
``torchrl_damac/envs/maps/`` (:data:`MAPS_DIR`) are the named scenarios, a map's name being its file's
stem (:data:`SCENARIOS`, :func:`get_scenario`), so a named map is one file.

A map file (the format of :func:`parse_map`; ``docs/guide/maps.md`` is the user's guide)::

    # Bottleneck (the paper's Fig. 1b): free comment lines start with '# '
    # n_agents: 3
    # max_steps: 200
    # routes: S->G
    #############
    #...........#
    #.SSSSSSSSS.#
    ...

Above the map, a line that starts with ``#`` and a space is a header line: ``# key: value`` sets
:data:`HEADER_SETTINGS` ``key``, anything else is a comment. ``n_agents``, ``max_steps`` and ``routes``
are required; ``agent_radius`` (0.075), ``goal_radius`` (0.1), ``cell_size`` (0.25) and ``reward`` have
defaults. The map rows follow: ``#`` wall, ``.`` free, a letter a free cell of the area of that letter.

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
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Mapping, NamedTuple, Sequence

import torch

Box = tuple[float, float, float, float]

__all__ = ["Box", "HEADER_SETTINGS", "MAPS_DIR", "MapFileError", "MapText", "RewardWeights", "Route",
           "SCENARIOS", "Scenario", "get_scenario", "parse_map"]

#: the folder of the named maps: ``<name>.txt`` is the scenario ``name`` (read at every look-up, so a
#: file added there is a scenario at once)
MAPS_DIR = Path(__file__).resolve().parent / "envs" / "maps"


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
        fields = ({f.name for f in dataclasses.fields(cls)}
                  - {"name", "bounds", "wall_boxes", "routes", "cell_size"})
        unknown = sorted(set(kwargs) - fields)
        if unknown:
            raise ValueError(f"Scenario.from_ascii({name!r}, ...): unknown option(s) {unknown}; "
                             f"allowed are {sorted(fields)}")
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
        allowed = set(wall_char) | {"."}
        for y, row in enumerate(rows):
            for x, ch in enumerate(row):
                if ch not in allowed and not ch.isalpha():
                    hint = ("; this looks like a map file's header line, which Scenario.from_map and "
                            "Scenario.from_file read" if _is_header_line(row) else "")
                    raise ValueError(
                        f"ASCII map {name!r}: unknown character {ch!r} at row {y}, column {x}; "
                        f"allowed are {wall_char!r} (wall), '.' (free) and letters (named free areas){hint}"
                    )
        widths = {len(r) for r in rows}
        if len(widths) != 1:
            lengths = [len(r) for r in rows]
            raise ValueError(f"ASCII map {name!r} has rows of unequal length {lengths}; "
                             "all rows must be equal")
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
            return (ox + col * c, oy + (n_rows - row - n_down) * c,
                    ox + (col + n_right) * c, oy + (n_rows - row) * c)

        walls = [cell_box(r, c0, w, h) for r, c0, w, h in _merge_cells(rows, {wall_char})]
        letters = {ch for row in rows for ch in row if ch.isalpha()}
        areas = {ch: tuple(cell_box(r, c0, w, h) for r, c0, w, h in _merge_cells(rows, {ch}))
                 for ch in letters}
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
        return cls(name=name, bounds=bounds, wall_boxes=tuple(walls), routes=tuple(built), cell_size=c,
                   **kwargs)

    # --------------------------------------------------------------- map files
    @classmethod
    def from_map(cls, name: str, text: str, *, source: str | None = None, **overrides) -> "Scenario":
        """Build a scenario from the text of a map file: the header's settings, then the map rows.

        ``overrides`` replace header settings (any of :data:`HEADER_SETTINGS`: ``n_agents=4``,
        ``max_steps=100``, ``routes=[("S", "G")]`` or ``routes="S->G"``, ``reward={"distance": 0.5}``, ...);
        a ``None`` value keeps the header's. ``source`` names the text in errors (default ``map 'name'``).

        Raises:
            MapFileError: (a ``ValueError``) naming the line and what is allowed, for a bad header line or
                map row, a route that names an area the map lacks, or a required setting that is missing.
        """
        source = source or f"map {name!r}"
        unknown = sorted(set(overrides) - set(HEADER_SETTINGS))
        if unknown:
            raise ValueError(f"unknown scenario option(s) {unknown}; allowed are {sorted(HEADER_SETTINGS)}")
        parsed = parse_map(text, source)
        settings, given = dict(parsed.settings), {}
        for key, value in overrides.items():
            if value is None:
                continue
            if key == "routes":
                value = _route_pairs(value, f"routes={value!r}")
            elif key == "reward" and isinstance(value, Mapping):
                value = {**settings.get("reward", {}), **value}
            settings[key] = given[key] = value
        missing = [key for key in REQUIRED_SETTINGS if key not in settings]
        if missing:
            lines = ", ".join(f"'# {key}: {_EXAMPLES[key]}'" for key in missing)
            raise MapFileError(f"{source} does not set {missing}: add {lines} to its header, above the map "
                               f"(or pass {', '.join(f'{k}=' for k in missing)})")
        routes = settings.pop("routes")
        for spawn, goal in routes:
            for letter in (spawn, goal):
                if letter not in parsed.areas:
                    where = "" if "routes" in given else f", line {parsed.lines['routes']}"
                    raise MapFileError(f"{source}{where}: route {(spawn, goal)!r} names area {letter!r}, "
                                       f"but the map has areas {list(parsed.areas)}")
        reward = settings.pop("reward", None)
        if isinstance(reward, Mapping):
            bad = sorted(set(reward) - set(_REWARD_KEYS))
            if bad:
                raise ValueError(f"unknown reward weight(s) {bad}; allowed are {list(_REWARD_KEYS)}")
            reward = RewardWeights(**reward)
        if reward is not None:
            settings["reward"] = reward
        try:
            return cls.from_ascii(name, list(parsed.rows), routes=routes, **{**_SETTING_DEFAULTS, **settings})
        except ValueError as err:
            raise MapFileError(f"{source}: {err}") from None

    @classmethod
    def from_file(cls, path: str | Path, *, name: str | None = None, **overrides) -> "Scenario":
        """Read a map file (header and map, see :func:`parse_map`); the scenario's name is the file's stem
        unless ``name`` is given. ``overrides`` as in :meth:`from_map`."""
        path = Path(path).expanduser()
        if not path.is_file():
            raise MapFileError(f"no map file {str(path)!r} (from {Path.cwd()})")
        return cls.from_map(name or path.stem, path.read_text(), source=f"map file {str(path)!r}",
                            **overrides)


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


# ------------------------------------------------------------------ map files


class MapFileError(ValueError):
    """A map file that cannot be read: the message names the file, the line and what is allowed."""


#: the settings of a map file's header (``# key: value`` above the map) and what each allows
HEADER_SETTINGS = {
    "n_agents": "an integer >= 1, the number of agents (required)",
    "max_steps": "an integer >= 1, the episode length in steps (required)",
    "routes": "spawn->goal pairs of area letters, comma separated, e.g. S->G or L->R, R->L (required)",
    "agent_radius": "a finite number > 0, the radius of every agent's disc in world units (default 0.075)",
    "goal_radius": "a finite number > 0: an agent closer than this to its goal is at its goal (default 0.1)",
    "cell_size": "a finite number > 0, the side of one map character in world units (default 0.25)",
    "reward": "weights as distance=W, collision=W, at_goal=W (any of them, each a number >= 0; "
              "defaults 0.1, 1, 1)",
}
REQUIRED_SETTINGS = ("n_agents", "max_steps", "routes")
_SETTING_DEFAULTS = {"agent_radius": 0.075, "goal_radius": 0.1, "cell_size": 0.25}
_EXAMPLES = {"n_agents": "2", "max_steps": "100", "routes": "S->G"}
_REWARD_KEYS = ("distance", "collision", "at_goal")
_SETTING_LINE = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)\s*:(.*)")


class MapText(NamedTuple):
    """A map file read by :func:`parse_map`."""

    rows: tuple[str, ...]  #: the map rows, row 0 the top of the world
    settings: dict  #: the header's settings, parsed: ``{"n_agents": 3, "routes": (("S", "G"),), ...}``
    lines: dict  #: the line (1-based) of each setting
    areas: tuple[str, ...]  #: the area letters of the map, sorted


def _positive_int(text: str) -> int:
    if not re.fullmatch(r"\+?[0-9]+", text) or int(text) < 1:
        raise ValueError(text)
    return int(text)


def _positive_float(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(text)
    return value


def _route_pairs(value, what: str) -> tuple[tuple[str, str], ...]:
    """``"S->G, R->L"``, ``["S->G"]`` or ``[("S", "G"), ["R", "L"]]`` -> ``(("S", "G"), ("R", "L"))``."""
    items = value.split(",") if isinstance(value, str) else value
    pairs = []
    try:
        for item in items:
            pair = [part.strip() for part in item.split("->")] if isinstance(item, str) else list(item)
            if len(pair) != 2 or not all(isinstance(p, str) and len(p) == 1 and p.isalpha() for p in pair):
                raise ValueError
            pairs.append((pair[0], pair[1]))
    except (TypeError, ValueError):
        pairs = []
    if not pairs:
        raise ValueError(f"{what} is not allowed: {HEADER_SETTINGS['routes']}")
    return tuple(pairs)


def _reward(text: str) -> dict:
    """``"distance=0.1, collision=1"`` (commas or spaces between) -> ``{"distance": 0.1, "collision": 1}``."""
    weights = {}
    for part in re.split(r"[,\s]+", re.sub(r"\s*=\s*", "=", text.strip())):
        key, eq, value = part.partition("=")
        if not eq or key not in _REWARD_KEYS or key in weights:
            raise ValueError(text)
        weight = float(value)
        if not (math.isfinite(weight) and weight >= 0):
            raise ValueError(text)
        weights[key] = weight
    return weights


_PARSERS = {"n_agents": _positive_int, "max_steps": _positive_int, "agent_radius": _positive_float,
            "goal_radius": _positive_float, "cell_size": _positive_float, "reward": _reward,
            "routes": lambda text: _route_pairs(text, repr(text))}


def _is_header_line(line: str) -> bool:
    """``#`` followed by white space (``# key: value`` or ``# a comment``), or ``#`` alone above the map."""
    return line.startswith("#") and (len(line) == 1 or line[1].isspace())


def parse_map(text: str, source: str = "map") -> MapText:
    """Read a map file's text: its header, then its map rows.

    * Blank lines are skipped everywhere, and each line's leading and trailing white space is ignored.
    * Above the map, a line that starts with ``#`` and a space (or is ``#`` alone) is a header line:
      ``# key: value`` sets the :data:`HEADER_SETTINGS` ``key``, any other text is a comment (a comment
      must not begin with a word and a colon: that reads as a setting, and an unknown one is an error).
    * The first other line starts the map: rows of equal length of ``#`` (wall), ``.`` (free) and letters
      (a free cell of the area of that letter; ``routes`` pairs these letters). The first row is the top.

    Raises:
        MapFileError: naming ``source``, the line (1-based) and what is allowed.
    """
    rows, row_lines, settings, lines = [], [], {}, {}
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        where = f"{source}, line {number}"
        if _is_header_line(line):
            if rows and len(line) > 1:
                raise MapFileError(f"{where}: a header line ({line!r}) below the map rows; settings and "
                                   "comments go above the map")
            if not rows:
                match = _SETTING_LINE.fullmatch(line[1:].strip())
                if match:
                    key, value = match.group(1), match.group(2).strip()
                    if key not in HEADER_SETTINGS:
                        raise MapFileError(f"{where}: unknown setting {key!r}; allowed are "
                                           f"{list(HEADER_SETTINGS)} (a comment must not begin with a word "
                                           "and a colon)")
                    if key in settings:
                        raise MapFileError(f"{where}: {key} is set twice (first on line {lines[key]})")
                    try:
                        settings[key] = _PARSERS[key](value)
                    except ValueError:
                        raise MapFileError(f"{where}: {key}: {value!r} is not allowed: {HEADER_SETTINGS[key]}"
                                           ) from None
                    lines[key] = number
                continue
        for column, ch in enumerate(line, start=1):
            if ch not in "#." and not ch.isalpha():
                looks_like_a_setting = line.startswith("#") and ":" in line
                hint = "; a header line starts with '# ' (a hash and a space)" if looks_like_a_setting else ""
                raise MapFileError(f"{where}, column {column}: unknown character {ch!r}; allowed in map rows "
                                   f"are '#' (wall), '.' (free) and letters (named free areas){hint}")
        if rows and len(line) != len(rows[0]):
            raise MapFileError(f"{where}: a map row of {len(line)} characters, but the first row (line "
                               f"{row_lines[0]}) has {len(rows[0])}; all rows must have the same length")
        rows.append(line)
        row_lines.append(number)
    if not rows:
        raise MapFileError(f"{source} has no map rows (below the header: '#' wall, '.' free, letters for "
                           "named areas)")
    areas = tuple(sorted({ch for row in rows for ch in row if ch.isalpha()}))
    return MapText(tuple(rows), settings, lines, areas)


# ------------------------------------------------------------ named maps


class _MapFolder(Mapping):
    """The named scenarios: ``{stem: path}`` of the ``*.txt`` files in :data:`MAPS_DIR`, listed at each
    access."""

    def _paths(self) -> dict[str, Path]:
        return {path.stem: path for path in sorted(Path(MAPS_DIR).glob("*.txt"))}

    def __getitem__(self, name: str) -> Path:
        return self._paths()[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._paths())

    def __len__(self) -> int:
        return len(self._paths())

    def __repr__(self) -> str:
        return f"SCENARIOS({sorted(self)} in {MAPS_DIR})"


#: the named scenarios: ``{name: map file}`` of the maps in :data:`MAPS_DIR` (``bottleneck``,
#: ``crossing_corridor``, ``open_room``, and any map file put there)
SCENARIOS: Mapping[str, Path] = _MapFolder()


def get_scenario(scenario: "str | Scenario", **overrides) -> Scenario:
    """Return a :class:`Scenario` by name (a map file's stem in :data:`MAPS_DIR`: ``"crossing_corridor"``,
    ``"bottleneck"``, ...) or pass one through.

    ``overrides`` replace the map's header settings (``n_agents=4``, ``max_steps=100``,
    ``reward={"distance": 0.5}``, ...; see :data:`HEADER_SETTINGS`), or, for a :class:`Scenario`, its fields.

    Example:
        >>> bottleneck = get_scenario("bottleneck")  # torchrl_damac/envs/maps/bottleneck.txt
        >>> bottleneck.n_agents, bottleneck.max_steps, [route.name for route in bottleneck.routes]
        (3, 200, ['S->G'])
        >>> get_scenario("bottleneck", n_agents=2, max_steps=50).max_steps
        50
    """
    if isinstance(scenario, Scenario):
        return scenario.replace(**overrides) if overrides else scenario
    if not isinstance(scenario, str) or scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; known scenarios are {sorted(SCENARIOS)} (the maps "
                         f"in {MAPS_DIR}); a map file elsewhere: Scenario.from_file(path)")
    return Scenario.from_file(SCENARIOS[scenario], **overrides)
