"""TorchRL losses: DAMAC (MAAC is DAMACLoss on the attention critic), COMA, discrete MADDPG, and the
shared multi-agent shape helpers. MAPPO is TorchRL's own ``torchrl.objectives.multiagent.MAPPOLoss``."""
from .coma import COMALoss
from .damac import DAMACLoss
from .maddpg import MADDPGLoss, straight_through_gumbel
from .utils import expand_to_agents

__all__ = ["COMALoss", "DAMACLoss", "MADDPGLoss", "expand_to_agents", "straight_through_gumbel"]
