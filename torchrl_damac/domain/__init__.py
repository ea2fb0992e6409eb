"""Domain knowledge: the A* utility lambda of DAMAC (paper Algorithm 2) on a coarse grid, as TorchRL
transforms.

* :mod:`.walls`: :class:`WallMap`, the walls of any environment (bounds, boxes, rotated
  :class:`Segment` walls, agent radius); our scenarios are wall maps too.
* :mod:`.grid`: rasterise a :class:`~torchrl_damac.envs.Scenario` or a :class:`WallMap` into an
  :class:`OccupancyGrid` (:mod:`.rotated`: the same rule for walls of any direction).
* :mod:`.fields`: shortest-path cost-to-go tables (scipy Dijkstra / BFS / user solver) and the
  normalisation ``lambda = 1 - c / (2 C_max)``.
* :mod:`.transforms`: :class:`AStarLambda` (writes ``("agents", "lambda")``) and
  :class:`LambdaRewardShaping` (``reward += beta * lambda``).
* :mod:`.map_lambda`: :class:`WallMapLambda`, lambda for any env from a :class:`WallMap`, positions and
  goals read from keys or by a function.
* :mod:`.figures`: pictures of the lambda field and a suggested path (``damac-figures lambda``).
"""
from .fields import (
    GridIndex, LambdaField, SolverFn, grid_graph, lambda_of_cost, lookup_lambda, normalise_costs,
    solve_all_pairs,
)
from .grid import OccupancyGrid, rasterise
from .map_lambda import WallMapLambda
from .transforms import AStarLambda, LambdaRewardShaping
from .walls import Segment, WallMap

__all__ = [
    "AStarLambda", "GridIndex", "LambdaField", "LambdaRewardShaping", "OccupancyGrid", "SolverFn",
    "grid_graph", "lambda_of_cost", "lookup_lambda", "normalise_costs", "rasterise", "solve_all_pairs",
    "Segment", "WallMap", "WallMapLambda",
]
