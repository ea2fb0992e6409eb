"""TorchRL losses: DAMAC (MAAC is DAMACLoss on the attention critic), discrete MADDPG, and the shared
multi-agent shape helpers."""
from .damac import DAMACLoss
from .maddpg import MADDPGLoss, straight_through_gumbel
from .utils import expand_to_agents

__all__ = ["DAMACLoss", "MADDPGLoss", "expand_to_agents", "straight_through_gumbel"]
