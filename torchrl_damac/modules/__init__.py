"""Actor and critic networks: the decentralised actor, the counterfactual critic and MAAC's attention
critic."""
from .actor import EpsilonMixedLogits, make_actor
from .attention_critic import AttentionCritic, make_attention_critic
from .critic import CounterfactualCritic, counterfactual_inputs, make_critic
from .maddpg_critic import MADDPGCritic, make_maddpg_critic
from .spec import NetworkSpec

__all__ = ["AttentionCritic", "EpsilonMixedLogits", "CounterfactualCritic", "MADDPGCritic", "NetworkSpec",
           "counterfactual_inputs", "make_actor", "make_attention_critic", "make_critic",
           "make_maddpg_critic"]
