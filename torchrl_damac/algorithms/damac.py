"""DAMAC (Saeed, Cullen, Erfani and Alpcan, IJCNN 2021): :class:`~torchrl_damac.DAMACLoss` on the MLP
counterfactual critic, off-policy, with the paper's hyperparameters (section V-A)."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch

from ..modules import NetworkSpec, make_actor, make_critic
from ..objectives import DAMACLoss
from .base import AlgoConfig, OffPolicyActorCritic

__all__ = ["Damac", "DamacConfig", "PRECISIONS"]

#: ``algo.precision`` -> the MLPs' compute dtype (None: the parameters' float32)
PRECISIONS = {"fp32": None, "bf16": torch.bfloat16}


@dataclass
class DamacConfig(AlgoConfig):
    """DAMAC's hyperparameters (``conf/algo/damac.yaml`` says where each comes from)."""

    name: str = "damac"
    lambda_reading: str = "next"  # next: lambda(o_{t+1}) | current: lambda(o_t)
    lambda_in_actor: bool = True  # beta * lambda in the actor's weight as eq. 3 (false: critic only)
    entropy_coeff: float = 0.0
    entropy_in_target: bool = True  # add entropy_coeff * H(pi_target(o')) to the bootstrap (soft value, MAAC)
    tau: float = 1e-3  # soft target update of critic and policy
    # MAAC's reward normalisation: every sampled r_i becomes (r_i - mean_i) / std_i over the replay
    # buffer's stored rewards of agent i; beta * lambda is added unnormalised by the loss
    normalise_rewards: bool = False
    # clip each agent's own network alone (its own gradient norm), as maddpg-pytorch and MAAC clip their
    # policies (and maddpg-pytorch its critics); False: one norm over all agents' parameters together. Only
    # the networks with one copy per agent (share_params=false): the actor, and MADDPG's critics
    clip_per_agent: bool = False
    # fp32 | bf16: the MLP networks' GEMMs and activations in bfloat16, float32 master weights and Adam
    # (the actor's and the MLP critic's; MAAC's attention critic stays float32)
    precision: str = "fp32"

    def validate(self) -> None:
        super().validate()
        if self.lambda_reading not in ("next", "current"):
            raise ValueError(f"config algo.lambda_reading={self.lambda_reading!r} is not allowed: "
                             "next or current")
        if self.precision not in PRECISIONS:
            raise ValueError(f"config algo.precision={self.precision!r} is not allowed: "
                             f"{' or '.join(PRECISIONS)}")


class Damac(OffPolicyActorCritic):
    """DAMAC: decentralised actors, the MLP counterfactual critic, ``beta * lambda`` in eq. 2-3."""

    config_class = DamacConfig
    lambda_through_loss = True
    title = "DAMAC"
    supports_replicas = True

    def __init__(self, cfg: DamacConfig, n_agents, obs_dim, n_actions, device="cpu", replicas: int = 1):
        self.normalise_rewards = cfg.normalise_rewards
        super().__init__(cfg, n_agents, obs_dim, n_actions, device, replicas)
        self.actor = self.loss.actor_network

    def _network_spec(self) -> NetworkSpec:
        return dataclasses.replace(super()._network_spec(), compute_dtype=PRECISIONS[self.cfg.precision])

    def _build_critic(self):
        return make_critic(self.n_agents, self.obs_dim, self.n_actions, spec=self.networks)

    def _loss_options(self) -> dict:
        return {}

    def _build_loss(self) -> DAMACLoss:
        c = self.cfg
        actor = make_actor(self.n_agents, self.obs_dim, self.n_actions, spec=self.networks)
        return DAMACLoss(actor, self._build_critic(), beta=c.beta, lambda_reading=c.lambda_reading,
                         lambda_in_actor=c.lambda_in_actor, entropy_coeff=c.entropy_coeff,
                         entropy_in_target=c.entropy_in_target, reduction=self.layout.loss_reduction,
                         **self._loss_options())
