"""The methods the app trains, one module each, behind one :class:`Algorithm` interface.

======  ==========  ==================================================  ==========================
name    policy      loss                                                "+ lambda" (``algo.beta``)
======  ==========  ==================================================  ==========================
damac   off-policy  ``DAMACLoss`` on the MLP counterfactual critic      in the loss (eq. 2-3)
maac    off-policy  ``DAMACLoss`` on the attention critic, MAAC's opts  in the loss (eq. 2-3)
maddpg  off-policy  ``MADDPGLoss`` (discrete, straight-through Gumbel)  reward shaping (eq. 4)
coma    on-policy   ``COMALoss`` (TD(lambda), counterfactual baseline)  reward shaping (eq. 4)
mappo   on-policy   TorchRL's ``MAPPOLoss`` with ``MultiAgentGAE``      reward shaping (eq. 4)
======  ==========  ==================================================  ==========================

``build_algorithm(cfg, n_agents, obs_dim, n_actions)`` builds one from its config, without Hydra.
"""
from .base import AlgoConfig, Algorithm, OffPolicyActorCritic
from .coma import Coma, ComaConfig
from .damac import Damac, DamacConfig
from .maac import Maac, MaacConfig
from .maddpg import Maddpg, MaddpgConfig
from .mappo import Mappo, MappoConfig, make_centralised_value

#: ``algo.name`` -> the algorithm class (its ``config_class`` is the config dataclass)
ALGORITHMS = {"damac": Damac, "maac": Maac, "coma": Coma, "maddpg": Maddpg, "mappo": Mappo}


def config_class(name: str) -> type:
    """The config dataclass of algorithm ``name`` (``ValueError`` naming the known ones)."""
    if name not in ALGORITHMS:
        raise ValueError(f"config algo.name={name!r} is not allowed: known algorithms are {list(ALGORITHMS)}")
    return ALGORITHMS[name].config_class


def build_algorithm(cfg: AlgoConfig, n_agents: int, obs_dim: int, n_actions: int, device="cpu",
                    replicas: int = 1) -> Algorithm:
    """The :class:`Algorithm` for ``cfg`` (its ``name`` picks the class); ``replicas`` copies side by side."""
    cls = ALGORITHMS.get(cfg.name)
    if cls is None:
        raise ValueError(f"cfg.name={cfg.name!r} is not allowed: known algorithms are {list(ALGORITHMS)}")
    if not isinstance(cfg, cls.config_class):
        raise TypeError(f"cfg.name={cfg.name!r} needs a {cls.config_class.__name__}, "
                        f"got {type(cfg).__name__}")
    return cls(cfg, n_agents, obs_dim, n_actions, device, replicas=replicas)


__all__ = ["ALGORITHMS", "AlgoConfig", "Algorithm", "Coma", "ComaConfig", "Damac", "DamacConfig", "Maac",
           "MaacConfig", "Maddpg", "MaddpgConfig", "Mappo", "MappoConfig", "OffPolicyActorCritic",
           "build_algorithm", "config_class", "make_centralised_value"]
