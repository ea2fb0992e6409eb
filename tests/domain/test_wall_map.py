"""WallMap and Segment: the walls of any environment (torchrl_damac.domain.walls)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from torchrl_damac import get_scenario
from torchrl_damac.domain import Segment, WallMap
from torchrl_damac.domain.walls import as_wall_map

BOUNDS = (0.0, 0.0, 2.0, 1.0)


def test_from_scenario_keeps_the_layout():
    scenario = get_scenario("bottleneck")
    wm = WallMap.from_scenario(scenario)
    assert (wm.bounds, wm.boxes, wm.agent_radius, wm.cell_size, wm.name) == (
        scenario.bounds, scenario.wall_boxes, scenario.agent_radius, scenario.cell_size, "bottleneck")
    assert as_wall_map(scenario) == wm and as_wall_map(wm) is wm
    with pytest.raises(TypeError, match="expected a WallMap or a Scenario"):
        as_wall_map("bottleneck")


def test_segment_geometry():
    seg = Segment.between((0.0, 0.0), (1.0, 1.0), thickness=0.2)
    assert seg.centre == (0.5, 0.5) and seg.length == pytest.approx(math.sqrt(2))
    assert seg.rotation == pytest.approx(math.pi / 4) and seg.quarter_turns is None and seg.axis_box() is None
    corners = seg.corners()
    assert np.allclose(np.linalg.norm(corners[1] - corners[0]), math.sqrt(2))
    assert np.allclose(np.linalg.norm(corners[2] - corners[1]), 0.2)
    assert Segment((1.0, 2.0), 2.0, 0.0, 0.5).axis_box() == (0.0, 1.75, 2.0, 2.25)
    assert Segment((1.0, 2.0), 2.0, -math.pi / 2, 0.5).axis_box() == (0.75, 1.0, 1.25, 3.0)
    assert Segment((1.0, 2.0), 2.0, 3 * math.pi, 0.0).quarter_turns == 2


def test_wall_boxes_holds_the_axis_aligned_segments():
    wm = WallMap(BOUNDS, boxes=[(0.5, 0.0, 0.6, 0.5)],
                 segments=[Segment((1.0, 0.5), 0.4, math.pi / 2), Segment((1.5, 0.5), 0.4, 0.3, 0.1)],
                 agent_radius=0.05, cell_size=0.1)
    assert wm.wall_boxes == ((0.5, 0.0, 0.6, 0.5), (1.0, 0.3, 1.0, 0.7))
    assert wm.rotated_segments == (wm.segments[1],)
    assert wm.replace(cell_size=0.05).cell_size == 0.05
    with pytest.raises(ValueError, match=r"unknown field\(s\) \['size'\]"):
        wm.replace(size=1)


@pytest.mark.parametrize("kwargs, error, match", [
    (dict(agent_radius=-0.1), ValueError, "agent_radius must be >= 0.*got -0.1"),
    (dict(agent_radius=float("nan")), ValueError, "agent_radius must be finite"),
    (dict(cell_size=0.0), ValueError, "cell_size must be > 0.*got 0.0"),
    (dict(cell_size="0.1"), TypeError, "cell_size must be a number"),
    (dict(boxes=[(1.0, 0.0, 0.5, 1.0)]), ValueError, "box 0 needs x_max >= x_min"),
    (dict(boxes=[(1.0, 0.0, 0.5)]), ValueError, r"box 0 must be \(x_min, y_min, x_max, y_max\)"),
    (dict(segments=[((0.0, 0.0), -1.0)]), ValueError, "Segment length must be >= 0, got -1.0"),
    (dict(segments=[((0.0,), 1.0)]), ValueError, r"Segment centre must be a point \(x, y\)"),
    (dict(segments=[((1.0, 0.5), 1.0)], agent_radius=0.0), ValueError, "segment 0 .* has no area"),
])
def test_bad_maps_are_refused(kwargs, error, match):
    base = dict(agent_radius=0.05, cell_size=0.1)
    with pytest.raises(error, match=match):
        WallMap(BOUNDS, **{**base, **kwargs})


def test_bad_bounds_are_refused():
    with pytest.raises(ValueError, match="bounds need x_max > x_min"):
        WallMap((0.0, 0.0, 0.0, 1.0), agent_radius=0.05, cell_size=0.1)


def test_max_cell_size():
    assert WallMap(BOUNDS, agent_radius=0.05, cell_size=0.1).max_cell_size() == math.inf
    wm = WallMap(BOUNDS, segments=[Segment((1.0, 0.5), 1.0, math.pi / 4, 0.1)], agent_radius=0.05,
                 cell_size=0.1)
    assert wm.max_cell_size() == pytest.approx(0.2 / math.sqrt(2))
