"""A map of walls: what lambda needs from any environment, and nothing else.

A :class:`WallMap` holds the world's bounds, its walls and the agent radius, so lambda (Algorithm 2)
can be computed for an environment that is not one of ours: its walls are written down (or read from a
simulator, :mod:`torchrl_damac.integrations.vmas`) as

* ``boxes``: axis-aligned boxes ``(x_min, y_min, x_max, y_max)`` (solid regions; a zero width or
  height is allowed, a wall of no thickness);
* ``segments``: straight walls of any direction, :class:`Segment` (a rectangle ``length`` long along
  the angle ``rotation`` and ``thickness`` thick across, centred at ``centre``; thickness 0 is a line,
  VMAS's ``Line``, and a rotated box is a segment as thick as the box is wide).

Walls are inflated by the agent radius ``r`` as in :mod:`~torchrl_damac.domain.grid`: an inflated box
grows by ``r`` on each side, an inflated segment is the rectangle ``(length + 2 r) x (thickness + 2 r)``
along the same axes; an agent's centre may be anywhere in the bounds shrunk by ``r`` and outside every
inflated wall (the free space ``F``). :func:`~torchrl_damac.domain.grid.rasterise` turns a map into the
occupancy grid; a segment whose rotation is a multiple of 90 degrees (within :data:`AXIS_TOLERANCE`)
is an axis-aligned box there, so it follows grid.py's exact rule; the rule for the others is in
:mod:`~torchrl_damac.domain.rotated`.

Our scenarios are wall maps too: :meth:`WallMap.from_scenario` (what
:class:`~torchrl_damac.domain.fields.LambdaField` does with a :class:`~torchrl_damac.envs.Scenario`).

Example:
    >>> import math
    >>> room = WallMap((0.0, 0.0, 4.0, 2.0), boxes=[(1.9, 0.0, 2.1, 1.4)],
    ...                segments=[Segment((3.0, 1.0), length=1.0, rotation=math.pi / 4, thickness=0.1)],
    ...                agent_radius=0.1, cell_size=0.1)
    >>> len(room.wall_boxes), len(room.rotated_segments)
    (1, 1)
"""
from __future__ import annotations

import math
from dataclasses import KW_ONLY, dataclass

import numpy as np

from ..scenario import Box, Scenario

__all__ = ["AXIS_TOLERANCE", "Segment", "WallMap", "as_wall_map"]

#: a segment whose rotation is within this many radians of a multiple of 90 degrees is axis-aligned
#: (VMAS stores rotations as float32, so ``pi / 2`` comes back 4e-8 off)
AXIS_TOLERANCE = 1e-6


def _finite(value, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{what} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{what} must be finite, got {value!r}")
    return value


def _point(value, what: str) -> tuple[float, float]:
    try:
        x, y = value
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a point (x, y), got {value!r}") from None
    return (_finite(x, f"{what}[0]"), _finite(y, f"{what}[1]"))


@dataclass(frozen=True)
class Segment:
    """A straight wall of any direction: a rectangle centred at ``centre``.

    Args:
        centre: world coordinates ``(x, y)`` of its middle.
        length: extent along the direction ``rotation`` (world units, ``>= 0``).
        rotation: angle of that direction from the +x axis, radians (VMAS's ``state.rot``).
        thickness: extent across it (``>= 0``; 0 is a line of no thickness).
    """

    centre: tuple[float, float]
    length: float
    rotation: float = 0.0
    thickness: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "centre", _point(self.centre, "Segment centre"))
        for name in ("length", "rotation", "thickness"):
            object.__setattr__(self, name, _finite(getattr(self, name), f"Segment {name}"))
        for name in ("length", "thickness"):
            if getattr(self, name) < 0:
                raise ValueError(f"Segment {name} must be >= 0, got {getattr(self, name)!r}")

    @classmethod
    def between(cls, start, end, thickness: float = 0.0) -> "Segment":
        """The segment from point ``start`` to point ``end``, ``thickness`` thick."""
        (x0, y0), (x1, y1) = _point(start, "Segment start"), _point(end, "Segment end")
        return cls(((x0 + x1) / 2, (y0 + y1) / 2), math.hypot(x1 - x0, y1 - y0),
                   math.atan2(y1 - y0, x1 - x0), thickness)

    @property
    def quarter_turns(self) -> int | None:
        """``k`` when ``rotation`` is ``k * 90`` degrees (mod 360, within :data:`AXIS_TOLERANCE`), else
        ``None``."""
        k = round(self.rotation / (math.pi / 2))
        return k % 4 if abs(self.rotation - k * math.pi / 2) <= AXIS_TOLERANCE else None

    def axis_box(self) -> Box | None:
        """The same wall as an axis-aligned box when it is axis-aligned (:attr:`quarter_turns`), else
        ``None``."""
        k = self.quarter_turns
        if k is None:
            return None
        (cx, cy), half_along, half_across = self.centre, self.length / 2, self.thickness / 2
        hx, hy = (half_along, half_across) if k % 2 == 0 else (half_across, half_along)
        return (cx - hx, cy - hy, cx + hx, cy + hy)

    def corners(self, inflate: float = 0.0) -> np.ndarray:
        """float64 ``[4, 2]``: the corners of the rectangle grown by ``inflate`` on each side, in order
        around it."""
        (cx, cy), c, s = self.centre, math.cos(self.rotation), math.sin(self.rotation)
        a, b = self.length / 2 + inflate, self.thickness / 2 + inflate
        along, across = np.array([c, s]), np.array([-s, c])
        signs = np.array([(-1, -1), (1, -1), (1, 1), (-1, 1)], dtype=np.float64)
        return np.array([cx, cy]) + signs[:, :1] * a * along + signs[:, 1:] * b * across


def _box(value, what: str) -> Box:
    try:
        x0, y0, x1, y1 = value
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be (x_min, y_min, x_max, y_max), got {value!r}") from None
    x0, y0, x1, y1 = (_finite(v, what) for v in (x0, y0, x1, y1))
    if x1 < x0 or y1 < y0:
        raise ValueError(f"{what} needs x_max >= x_min and y_max >= y_min, got {(x0, y0, x1, y1)!r}")
    return (x0, y0, x1, y1)


@dataclass(frozen=True)
class WallMap:
    """Bounds, walls and agent radius: the layout lambda is computed on (module docstring).

    Args:
        bounds: world box ``(x_min, y_min, x_max, y_max)``; outside it is solid, and agent centres stay
            ``agent_radius`` inside it.
        boxes: axis-aligned wall boxes ``(x_min, y_min, x_max, y_max)``.
        segments: walls of any direction, :class:`Segment` (or ``(centre, length, rotation,
            thickness)`` tuples).
        agent_radius: radius of the agents' discs, ``>= 0``: the walls are inflated by it.
        cell_size: the default grid resolution (cell side, world units, ``> 0``).
        name: what error messages call the map.

    Raises:
        ValueError, TypeError: a bad bound, box, segment, radius or cell size (the message names it), or
        a wall that covers no area once inflated (no thickness and ``agent_radius`` 0).
    """

    bounds: Box
    _: KW_ONLY
    boxes: tuple[Box, ...] = ()
    segments: tuple[Segment, ...] = ()
    agent_radius: float
    cell_size: float
    name: str = "wall_map"

    def __post_init__(self):
        x0, y0, x1, y1 = _box(self.bounds, "WallMap bounds")
        if not (x1 > x0 and y1 > y0):
            raise ValueError(f"WallMap bounds need x_max > x_min and y_max > y_min, got {self.bounds!r}")
        object.__setattr__(self, "bounds", (x0, y0, x1, y1))
        boxes = tuple(_box(b, f"WallMap box {k}") for k, b in enumerate(self.boxes))
        object.__setattr__(self, "boxes", boxes)
        segments = tuple(s if isinstance(s, Segment) else Segment(*s) for s in self.segments)
        object.__setattr__(self, "segments", segments)
        r = _finite(self.agent_radius, "WallMap agent_radius")
        if r < 0:
            raise ValueError(f"WallMap agent_radius must be >= 0 (the agents' disc radius), got {r!r}")
        object.__setattr__(self, "agent_radius", r)
        h = _finite(self.cell_size, "WallMap cell_size")
        if h <= 0:
            raise ValueError(f"WallMap cell_size must be > 0 (grid cell side in world units), got {h!r}")
        object.__setattr__(self, "cell_size", h)
        if r == 0:
            for k, (bx0, by0, bx1, by1) in enumerate(self.boxes):
                if bx1 == bx0 or by1 == by0:
                    raise ValueError(f"WallMap box {k} {self.boxes[k]} has no area and agent_radius is 0: it "
                                     "would block nothing; give it a thickness or the agents a radius")
            for k, seg in enumerate(self.segments):
                if seg.length == 0 or seg.thickness == 0:
                    raise ValueError(f"WallMap segment {k} {seg} has no area and agent_radius is 0: it "
                                     "would block nothing; give it a thickness or the agents a radius")

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> "WallMap":
        """The walls of one of our :class:`~torchrl_damac.envs.Scenario` values (bounds, wall boxes, agent
        radius, cell size, name); its routes and rules are not part of a wall map."""
        return cls(scenario.bounds, boxes=scenario.wall_boxes, agent_radius=scenario.agent_radius,
                   cell_size=scenario.cell_size, name=scenario.name)

    @property
    def wall_boxes(self) -> tuple[Box, ...]:
        """The axis-aligned walls: :attr:`boxes`, then the axis-aligned segments as boxes (the walls
        grid.py's exact rule rasterises; the name is :class:`~torchrl_damac.envs.Scenario`'s)."""
        aligned = (seg.axis_box() for seg in self.segments)
        return self.boxes + tuple(box for box in aligned if box is not None)

    @property
    def rotated_segments(self) -> tuple[Segment, ...]:
        """The segments that are not axis-aligned (:mod:`~torchrl_damac.domain.rotated`)."""
        return tuple(seg for seg in self.segments if seg.quarter_turns is None)

    def max_cell_size(self) -> float:
        """The coarsest cell side at which every segment, inflated, is at least as thick as a grid cell is
        wide across it: ``min(length, thickness) + 2 r >= h (|cos| + |sin|)`` of its rotation (``inf``
        without segments). :func:`~torchrl_damac.domain.grid.rasterise` refuses coarser cells: one cell
        could then hold free space on both sides of a segment and join them
        (:mod:`~torchrl_damac.domain.rotated`). Boxes are not checked (grid.py's rule, as for scenarios)."""
        return min(self.segment_cell_limits, default=math.inf)

    @property
    def segment_cell_limits(self) -> tuple[float, ...]:
        """Per segment, the coarsest cell side that :meth:`max_cell_size` allows for it."""
        return tuple((min(seg.length, seg.thickness) + 2 * self.agent_radius)
                     / (abs(math.cos(seg.rotation)) + abs(math.sin(seg.rotation))) for seg in self.segments)

    def replace(self, **changes) -> "WallMap":
        """A copy with some fields changed (``cell_size``, ``agent_radius``, ``segments``, ...)."""
        fields = {"bounds": self.bounds, "boxes": self.boxes, "segments": self.segments,
                  "agent_radius": self.agent_radius, "cell_size": self.cell_size, "name": self.name}
        unknown = sorted(set(changes) - set(fields))
        if unknown:
            raise ValueError(f"WallMap.replace: unknown field(s) {unknown}; allowed are {sorted(fields)}")
        fields.update(changes)
        bounds = fields.pop("bounds")
        return WallMap(bounds, **fields)


def as_wall_map(layout: "WallMap | Scenario") -> WallMap:
    """``layout`` itself if it is a :class:`WallMap`, the walls of a :class:`~torchrl_damac.envs.Scenario`
    otherwise (:meth:`WallMap.from_scenario`)."""
    if isinstance(layout, WallMap):
        return layout
    if isinstance(layout, Scenario):
        return WallMap.from_scenario(layout)
    raise TypeError(f"expected a WallMap or a Scenario, got {type(layout).__name__} {layout!r}")

