"""torchrl_damac: DAMAC (Domain-Aware Multiagent Actor-Critic) as a TorchRL plugin."""
from .envs import NavigationEnv, Scenario, get_scenario, make_env

__all__ = ["NavigationEnv", "Scenario", "get_scenario", "make_env"]
__version__ = "0.1.0"
