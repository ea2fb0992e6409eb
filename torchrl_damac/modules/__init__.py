"""Actor and critic networks of DAMAC (decentralised actor, counterfactual critic)."""
from .actor import make_actor
from .critic import CounterfactualCritic, counterfactual_inputs, make_critic

__all__ = ["CounterfactualCritic", "counterfactual_inputs", "make_actor", "make_critic"]
