"""One way to draw a map: the layout, lambda and heatmap figures draw the same walls through
:func:`torchrl_damac.drawing.draw_scenario`, and its area styles draw what they say."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.colors import to_hex  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from torchrl_damac.drawing import FLOOR_COLOUR, WALL_COLOUR, draw_scenario, legend_handles  # noqa: E402
from torchrl_damac.scenario import get_scenario  # noqa: E402


def walls_of(ax) -> set:
    """The wall rectangles on ``ax``: (corner, width, height, zorder) of each patch in the wall colour."""
    return {(tuple(np.round(p.get_xy(), 9)), round(p.get_width(), 9), round(p.get_height(), 9),
             p.get_zorder()) for p in ax.patches if to_hex(p.get_facecolor()) == WALL_COLOUR}


def expected_walls(scenario) -> set:
    return {((round(x0, 9), round(y0, 9)), round(x1 - x0, 9), round(y1 - y0, 9), 3)
            for x0, y0, x1, y1 in scenario.wall_boxes}


def test_the_layout_lambda_and_heatmap_figures_draw_the_same_walls(tmp_path, monkeypatch):
    from torchrl_damac.analysis.plots import plot_heatmaps
    from torchrl_damac.domain import LambdaField
    from torchrl_damac.domain.figures import corner_start_goal, plot_lambda_field
    from torchrl_damac.envs.figures import draw_layout

    scenario = get_scenario("bottleneck")
    fig, ax = plt.subplots()
    draw_layout(ax, scenario)
    layout = walls_of(ax)
    plt.close(fig)
    ax, _ = plot_lambda_field(LambdaField(scenario), *corner_start_goal(scenario))
    field = walls_of(ax)
    plt.close(ax.figure)
    saved = []
    monkeypatch.setattr(Figure, "savefig", lambda fig, *a, **k: saved.append(fig))
    plot_heatmaps(scenario, [np.zeros((5, 3, 2))], ["a"], tmp_path / "h.png")
    heatmap = walls_of(saved[0].axes[0])
    assert layout == field == heatmap == expected_walls(scenario)


@pytest.mark.parametrize("areas, n_area_patches", [("filled", 2), ("outline", 2), (None, 0)])
def test_areas_and_floor_are_drawn_as_asked(areas, n_area_patches):
    scenario = get_scenario("crossing_corridor")  # two routes of one spawn and one goal box each
    fig, ax = plt.subplots()
    draw_scenario(ax, scenario, areas=areas)
    floor = [p for p in ax.patches if to_hex(p.get_facecolor()) == FLOOR_COLOUR]
    assert len(floor) == 1  # under everything else
    assert floor[0].get_zorder() < min(p.get_zorder() for p in ax.patches if p not in floor)
    n_walls = len(scenario.wall_boxes)
    assert len(ax.patches) == 1 + n_walls + n_area_patches * len(scenario.routes)
    assert ax.get_xlim() == (scenario.bounds[0], scenario.bounds[2]) and ax.get_aspect() == 1.0
    assert list(ax.get_xticks()) == [] and list(ax.get_yticks()) == []
    plt.close(fig)


def test_filled_areas_take_one_colour_per_route_and_outlines_lie_above_the_walls():
    scenario = get_scenario("crossing_corridor")
    fig, (filled, outlined) = plt.subplots(1, 2)
    draw_scenario(filled, scenario, areas="filled", floor=False)
    draw_scenario(outlined, scenario, areas="outline", floor=False, ticks=True)
    spawn_colours = {to_hex(p.get_facecolor()) for p in filled.patches if p.get_hatch() is None
                     and to_hex(p.get_facecolor()) != WALL_COLOUR}
    assert len(spawn_colours) == 2  # one per route
    outlines = [p for p in outlined.patches if to_hex(p.get_facecolor(), keep_alpha=True) == "#00000000"]
    assert len(outlines) == 4 and min(p.get_zorder() for p in outlines) > 3  # above the walls (zorder 3)
    assert len(outlined.get_xticks()) > 0  # ticks kept
    plt.close(fig)


def test_legend_handles_match_the_area_style():
    assert [h.get_label() for h in legend_handles("filled", routes=2)] == [
        "wall", "spawn area (route 1)", "goal area (route 1)", "spawn area (route 2)", "goal area (route 2)"]
    assert [h.get_label() for h in legend_handles("filled")] == ["wall", "spawn area", "goal area"]
    assert [h.get_label() for h in legend_handles("outline", wall=False)] == ["spawn area", "goal area"]
    assert [h.get_label() for h in legend_handles(None)] == ["wall"]
    with pytest.raises(ValueError, match="areas='hatched' is not allowed: 'filled', 'outline' or None"):
        legend_handles("hatched")
    with pytest.raises(ValueError, match="areas='hatched' is not allowed"):
        draw_scenario(plt.gca(), get_scenario("open_room"), areas="hatched")
    plt.close("all")
