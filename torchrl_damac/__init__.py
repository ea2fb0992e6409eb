"""torchrl_damac: DAMAC (Domain-Aware Multiagent Actor-Critic) as a TorchRL plugin.

* :func:`make_env` / :class:`NavigationEnv`: the paper's scenarios as batched TorchRL multi-agent envs.
* :func:`make_parallel_env`: the same physics as a PettingZoo ``ParallelEnv``.
* :class:`AStarLambda` / :class:`LambdaRewardShaping`: the A* utility lambda as TorchRL transforms.
* :class:`DAMACLoss`, :func:`make_actor`, :func:`make_critic`: the loss and its networks.
* :class:`COMALoss`, :class:`MADDPGLoss`, :func:`make_attention_critic` (MAAC): the baselines' losses and
  networks; :mod:`torchrl_damac.algorithms` puts each method (and MAPPO) behind one interface.
"""
from .domain import AStarLambda, LambdaRewardShaping
from .envs import NavigationEnv, Scenario, get_scenario, make_env
from .envs.pettingzoo import make_parallel_env
from .modules import make_actor, make_attention_critic, make_critic
from .objectives import COMALoss, DAMACLoss, MADDPGLoss

__all__ = [
    "AStarLambda", "COMALoss", "DAMACLoss", "LambdaRewardShaping", "MADDPGLoss", "NavigationEnv", "Scenario",
    "get_scenario", "make_actor", "make_attention_critic", "make_critic", "make_env", "make_parallel_env",
]
__version__ = "0.1.0"
