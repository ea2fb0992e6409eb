"""Draw a scenario's map on a matplotlib axes, the one way every figure of the package draws it.

:func:`draw_scenario` paints the floor, the walls and (optionally) each route's spawn and goal areas, then
frames the axes on the world's bounds; :func:`legend_handles` gives legend entries that match. The layout
figure (:mod:`torchrl_damac.envs.figures`), the lambda field (:mod:`torchrl_damac.domain.figures`) and the
trajectory heatmaps (:mod:`torchrl_damac.analysis.plots`) all draw through it, so their walls look alike.

Like :mod:`torchrl_damac.scenario` this is a leaf module (it imports only the scenario data and
matplotlib), so both ``envs`` and ``domain`` may use it. Marks drawn over the map (agents, paths) use
``zorder=ABOVE_MAP`` or more.
"""
from __future__ import annotations

from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Polygon, Rectangle

from .scenario import Scenario

__all__ = ["ABOVE_MAP", "AREA_STYLES", "FLOOR_COLOUR", "WALL_COLOUR", "draw_scenario", "legend_handles"]

#: the GIF frames' colours too (``envs/render.py`` rasterises them as RGB, tests/envs/test_render.py checks
#: that they agree)
WALL_COLOUR = "#3c3c46"
FLOOR_COLOUR = "#f5f5f0"
#: ``areas=`` of :func:`draw_scenario`: "filled" shades spawn areas and hatches goal areas in one colour per
#: route (a layout, nothing under it); "outline" draws spawn areas dashed blue and goal areas solid green
#: over an image (a heatmap), whatever the route; None leaves them out
AREA_STYLES = ("filled", "outline", None)
_ROUTE_COLOURS = ("#cfe3f7", "#fde2c8")  # filled areas, cycled over routes
_SPAWN_OUTLINE, _GOAL_OUTLINE = "#2b7bba", "#2e9e44"
_FLOOR, _FILL, _HATCH, _WALLS, _OUTLINE = 0, 1, 2, 3, 4  # zorders: images under the map use 0 or 1
ABOVE_MAP = 5


def _box(box, **style) -> Rectangle:
    x0, y0, x1, y1 = box
    return Rectangle((x0, y0), x1 - x0, y1 - y0, **style)


def _check_areas(areas) -> None:
    if areas not in AREA_STYLES:
        raise ValueError(f"areas={areas!r} is not allowed: 'filled', 'outline' or None")


def draw_scenario(ax, scenario: Scenario, *, areas: str | None = "filled", floor: bool = True,
                  ticks: bool = False) -> None:
    """Draw ``scenario``'s map on ``ax``: the floor, the areas (see :data:`AREA_STYLES`) and the walls.

    Args:
        ax: a matplotlib ``Axes``; its limits become the world's bounds and its aspect equal.
        scenario: the map to draw: a :class:`~torchrl_damac.scenario.Scenario`, or anything with its
            ``bounds``, ``wall_boxes`` and ``routes`` (and optionally ``wall_segments``, walls of any
            direction: :class:`~torchrl_damac.integrations.vmas_task.VmasTask`).
        areas: ``"filled"``, ``"outline"`` or ``None``.
        floor: paint the bounds in :data:`FLOOR_COLOUR`; ``False`` where an image (counts, lambda) drawn
            with ``zorder`` 0 or 1 is the floor.
        ticks: keep the axes' ticks (a figure with x and y labels); ``False`` removes them.

    Example:
        >>> import matplotlib.pyplot as plt
        >>> from torchrl_damac.scenario import get_scenario
        >>> bottleneck = get_scenario("bottleneck")  # 8 wall boxes, one spawn box and one goal box
        >>> fig, ax = plt.subplots()
        >>> draw_scenario(ax, bottleneck, areas="outline", floor=False)  # as over a heatmap
        >>> len(ax.patches), ax.get_xlim() == (bottleneck.bounds[0], bottleneck.bounds[2])
        (10, True)
        >>> plt.close(fig)
    """
    _check_areas(areas)
    if floor:
        ax.add_patch(_box(scenario.bounds, facecolor=FLOOR_COLOUR, edgecolor="none", zorder=_FLOOR))
    for k, route in enumerate(scenario.routes):
        colour = _ROUTE_COLOURS[k % len(_ROUTE_COLOURS)]
        for box in route.spawn:
            if areas == "filled":
                ax.add_patch(_box(box, facecolor=colour, edgecolor="none", zorder=_FILL))
            elif areas == "outline":
                ax.add_patch(_box(box, facecolor="none", edgecolor=_SPAWN_OUTLINE, ls="--", lw=1.0,
                                  zorder=_OUTLINE))
        for box in route.goal:
            if areas == "filled":
                ax.add_patch(_box(box, facecolor="none", hatch="///", edgecolor=colour, linewidth=0,
                                  zorder=_HATCH))
            elif areas == "outline":
                ax.add_patch(_box(box, facecolor="none", edgecolor=_GOAL_OUTLINE, ls="-", lw=1.0,
                                  zorder=_OUTLINE))
    for box in scenario.wall_boxes:
        ax.add_patch(_box(box, facecolor=WALL_COLOUR, edgecolor="none", zorder=_WALLS))
    for segment in getattr(scenario, "wall_segments", ()):  # walls of any direction (a VMAS task's)
        ax.add_patch(Polygon(segment.corners(), closed=True, facecolor=WALL_COLOUR, edgecolor="none",
                             zorder=_WALLS))
    x0, y0, x1, y1 = scenario.bounds
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    if not ticks:
        ax.set_xticks([])
        ax.set_yticks([])


def legend_handles(areas: str | None = "filled", *, routes: int = 1, wall: bool = True) -> list:
    """Legend entries for what :func:`draw_scenario` drew with ``areas``: the wall (if ``wall``), then each
    area; filled areas come per route, for the first ``routes`` routes (labelled "(route k)" if several)."""
    _check_areas(areas)
    handles = [Patch(facecolor=WALL_COLOUR, label="wall")] if wall else []
    if areas == "outline":
        handles += [Line2D([], [], color=_SPAWN_OUTLINE, ls="--", label="spawn area"),
                    Line2D([], [], color=_GOAL_OUTLINE, label="goal area")]
    elif areas == "filled":
        for k in range(routes):
            colour = _ROUTE_COLOURS[k % len(_ROUTE_COLOURS)]
            which = f" (route {k + 1})" if routes > 1 else ""
            handles += [Patch(facecolor=colour, label=f"spawn area{which}"),
                        Patch(facecolor="none", hatch="///", edgecolor=colour, label=f"goal area{which}")]
    return handles
