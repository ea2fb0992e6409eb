"""Navigation scenarios as batched TorchRL multi-agent environments with MPE physics."""
from .navigation import NavigationEnv, make_env
from .physics import ACTION_DIRECTIONS, MPEConstants
from .scenario import SCENARIOS, RewardWeights, Route, Scenario, get_scenario
from .world import N_ACTIONS, NavigationWorld

__all__ = [
    "ACTION_DIRECTIONS", "MPEConstants", "N_ACTIONS", "NavigationEnv", "NavigationWorld", "RewardWeights",
    "Route", "SCENARIOS", "Scenario", "get_scenario", "make_env",
]
