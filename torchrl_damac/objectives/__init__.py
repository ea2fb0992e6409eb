"""TorchRL losses: DAMAC and the shared multi-agent shape helpers."""
from .damac import DAMACLoss
from .utils import expand_to_agents

__all__ = ["DAMACLoss", "expand_to_agents"]
