"""Navigation scenarios as batched TorchRL multi-agent environments with MPE physics.

The scenario data (:class:`Scenario`, the map files, :func:`get_scenario`) live in the leaf module
:mod:`torchrl_damac.scenario`; they are re-exported here."""
from ..scenario import (
    MAPS_DIR, SCENARIOS, MapFileError, RewardWeights, Route, Scenario, get_scenario, parse_map,
)
from .navigation import NavigationEnv, make_env
from .physics import ACTION_DIRECTIONS, MPEConstants
from .world import N_ACTIONS, NavigationWorld

__all__ = [
    "ACTION_DIRECTIONS", "MAPS_DIR", "MPEConstants", "MapFileError", "N_ACTIONS", "NavigationEnv",
    "NavigationWorld", "RewardWeights", "Route", "SCENARIOS", "Scenario", "get_scenario", "make_env",
    "parse_map",
]
