"""The scenario data, re-exported: :class:`Scenario` and the map files live in the leaf module
:mod:`torchrl_damac.scenario` (which both ``envs`` and ``domain`` import); this name is kept so that
``from torchrl_damac.envs.scenario import Scenario`` goes on working."""
from __future__ import annotations

from ..scenario import (  # noqa: F401
    HEADER_SETTINGS, MAPS_DIR, SCENARIOS, Box, MapFileError, MapText, RewardWeights, Route, Scenario,
    get_scenario, parse_map,
)

__all__ = ["Box", "HEADER_SETTINGS", "MAPS_DIR", "MapFileError", "MapText", "RewardWeights", "Route",
           "SCENARIOS", "Scenario", "get_scenario", "parse_map"]
