"""Our scenarios keep their lambda values, bit for bit, now that they go through WallMap.

The reference is the rasteriser as it was (``legacy_raster.py``, frozen) plus the unchanged solver and
normalisation; the grids' digests below were also recorded with the old code, before the change.
"""
from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest
import torch
from legacy_raster import legacy_rasterise

from torchrl_damac import get_scenario
from torchrl_damac.domain import (
    AStarLambda, GridIndex, LambdaField, OccupancyGrid, WallMap, WallMapLambda, lookup_lambda,
    normalise_costs, rasterise, solve_all_pairs,
)
from torchrl_damac.domain.rotated import rasterise_rotated

SCENARIOS = ("bottleneck", "crossing_corridor", "open_room")
RESOLUTIONS = (None, 0.125, 0.1)  # the map's own cell, and two finer grids (0.1 does not divide the maps)

#: sha256 (first 16 hex digits) of (free, joined_x, joined_y), recorded with the rasteriser before WallMap
BEFORE = {
    ("bottleneck", None): "0f476868515e7bb9", ("bottleneck", 0.125): "a7417a07886fcd9b",
    ("bottleneck", 0.1): "902669a435fea9f2", ("crossing_corridor", None): "796fd8c8286cf866",
    ("crossing_corridor", 0.125): "0ee171d71803989d", ("crossing_corridor", 0.1): "fc778ae87a0145f9",
    ("open_room", None): "52fe922e712867c7", ("open_room", 0.125): "aeca1c22752091d6",
    ("open_room", 0.1): "3fb102a9c78c01b7",
}


def digest(free, joined_x, joined_y) -> str:
    parts = (np.packbits(a).tobytes() + str(a.shape).encode() for a in (free, joined_x, joined_y))
    return hashlib.sha256(b"".join(parts)).hexdigest()[:16]


def legacy_grid(scenario, h) -> OccupancyGrid:
    h = scenario.cell_size if h is None else h
    free, joined_x, joined_y = legacy_rasterise(scenario, h)
    return OccupancyGrid(origin=scenario.bounds[:2], resolution=h, free=free, joined_x=joined_x,
                         joined_y=joined_y)


def same_grid(a: OccupancyGrid, b: OccupancyGrid) -> bool:
    return (a.origin == b.origin and a.resolution == b.resolution
            and all(np.array_equal(x, y) for x, y in ((a.free, b.free), (a.joined_x, b.joined_x),
                                                      (a.joined_y, b.joined_y))))


@pytest.mark.parametrize("resolution", RESOLUTIONS)
@pytest.mark.parametrize("name", SCENARIOS)
def test_grid_is_unchanged(name, resolution):
    scenario = get_scenario(name)
    old = legacy_grid(scenario, resolution)
    assert digest(old.free, old.joined_x, old.joined_y) == BEFORE[name, resolution]
    for layout in (scenario, WallMap.from_scenario(scenario)):
        assert same_grid(rasterise(layout, resolution), old)


@pytest.mark.parametrize("connectivity", (4, 8))
@pytest.mark.parametrize("resolution", RESOLUTIONS)
@pytest.mark.parametrize("name", SCENARIOS)
def test_field_and_lookup_are_unchanged(name, resolution, connectivity):
    scenario = get_scenario(name)
    old = legacy_grid(scenario, resolution)
    old_lambda, old_c_max = normalise_costs(solve_all_pairs(old, connectivity=connectivity))
    old_lambda = old_lambda.astype(np.float32)
    walls = WallMap.from_scenario(scenario)
    for layout in (scenario, walls):
        field = LambdaField(layout, resolution, connectivity)
        assert field.lambda_table.dtype == np.float32 and np.array_equal(field.lambda_table, old_lambda)
        assert field.c_max == old_c_max

    # lookups at random positions and goals, some outside the map (clamped) or inside walls
    gen = torch.Generator().manual_seed(0)
    x0, y0, x1, y1 = scenario.bounds
    low, span = torch.tensor([x0 - 0.2, y0 - 0.2]), torch.tensor([x1 - x0 + 0.4, y1 - y0 + 0.4])
    position = low + span * torch.rand(64, 5, 2, generator=gen)
    goal = low + span * torch.rand(64, 5, 2, generator=gen)
    expected = lookup_lambda(position, goal, torch.from_numpy(old_lambda), GridIndex.from_grid(old))
    ours = AStarLambda(scenario, resolution, connectivity).lookup(position, goal)
    theirs = WallMapLambda(walls, resolution, connectivity).lookup(position, goal)
    assert torch.equal(ours, expected) and torch.equal(theirs, expected)


@pytest.mark.parametrize("resolution", (0.25, 0.2, 0.15, 0.125, 0.1, 0.5))
@pytest.mark.parametrize("name", SCENARIOS)
def test_rotated_rasteriser_agrees_on_boxes(name, resolution):
    """The segments' rasteriser (used for maps with segments) gives grid.py's exact grid on box maps: two
    exact computations of one rule (at resolutions where no inflated face falls on a cell edge, which
    the box code keeps as a sliver of float error and the other leaves out)."""
    scenario = get_scenario(name)
    x0, y0, x1, y1 = scenario.bounds
    nx, ny = (int(math.ceil(side / resolution - 1e-9)) for side in (x1 - x0, y1 - y0))
    edges_x, edges_y = x0 + np.arange(nx + 1) * resolution, y0 + np.arange(ny + 1) * resolution
    general = rasterise_rotated(WallMap.from_scenario(scenario), edges_x, edges_y)
    for got, want in zip(general, legacy_rasterise(scenario, resolution)):
        assert np.array_equal(got, want)
