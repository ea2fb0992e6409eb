"""Discrete MADDPG (Lowe et al., "Multi-Agent Actor-Critic for Mixed Cooperative-Competitive
Environments", NeurIPS 2017), as maddpg-pytorch runs it on MPE: :class:`~torchrl_damac.MADDPGLoss`.

Departures from maddpg-pytorch's discrete branch (``conf/algo/maddpg.yaml`` says them beside each key):

* the hyperparameters are the paper's shared ones (gamma 0.99, tau 0.001, lr 1e-3, 128 units; the
  reference: 0.95, 0.01, 0.01, 64), as the paper tuned every baseline to DAMAC's settings;
* in the actor step agent ``i`` plays its straight-through Gumbel sample and the other agents their current
  greedy actions, as maddpg-pytorch does (epymarl feeds the others' detached Gumbel samples);
* the gradient-norm clip of 0.5 is the reference's, each agent's networks alone (``clip_per_agent=True``,
  the default; ``False`` clips all agents' parameters together, which measured weaker: benchmarks/RESULTS.md);
* all agents are updated at once on one shared sample (the reference updates agent by agent, each on a
  sample of its own).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from ..modules import make_actor, make_maddpg_critic
from ..objectives import MADDPGLoss
from .base import AlgoConfig, OffPolicyActorCritic

__all__ = ["Maddpg", "MaddpgConfig"]


@dataclass
class MaddpgConfig(AlgoConfig):
    """Discrete MADDPG's hyperparameters (``conf/algo/maddpg.yaml``)."""

    name: str = "maddpg"
    beta: float = 0.0  # the method without lambda; beta > 0 shapes its training rewards
    tau: float = 1e-3  # the paper's shared setting (maddpg-pytorch: 0.01)
    logits_reg_coeff: float = 1e-3  # maddpg-pytorch's 1e-3 * mean(logits^2)
    temperature: float = 1.0  # Gumbel-softmax temperature
    max_grad_norm: Optional[float] = 0.5  # maddpg-pytorch clips both networks at 0.5
    # clip each agent's own network alone (its own gradient norm), as maddpg-pytorch and MAAC clip their
    # policies (and maddpg-pytorch its critics); False: one norm over all agents' parameters together. Only
    # the networks with one copy per agent (share_params=false): the actor, and MADDPG's critics
    clip_per_agent: bool = True

    def validate(self) -> None:
        super().validate()
        if self.logits_reg_coeff < 0:
            raise ValueError(f"config algo.logits_reg_coeff={self.logits_reg_coeff!r} is not allowed: "
                             "must be >= 0")
        if not self.temperature > 0:
            raise ValueError(f"config algo.temperature={self.temperature!r} is not allowed: must be > 0")


class Maddpg(OffPolicyActorCritic):
    """Discrete MADDPG: straight-through Gumbel actors, per-agent critics on all observations and all
    one-hot actions. Rollouts sample the policies' softmax (the Gumbel-max sample's distribution);
    ``beta`` shapes the training rewards."""

    config_class = MaddpgConfig
    title = "MADDPG"
    per_agent_critic = True  # one critic per agent on all observations and actions: clip_per_agent clips each
    supports_replicas = True

    def _build_loss(self) -> MADDPGLoss:
        c = self.cfg
        self.actor = make_actor(self.n_agents, self.obs_dim, self.n_actions, spec=self.networks)
        # one critic per agent whatever share_params (the spec's num_cells, depth, device and replicas)
        critic = make_maddpg_critic(self.n_agents, self.obs_dim, self.n_actions, spec=self.networks)
        # the loss takes the logits module; the collector runs the whole actor on the same parameters
        return MADDPGLoss(self.actor.module[0], critic, logits_reg_coeff=c.logits_reg_coeff,
                          temperature=c.temperature, reduction=self.layout.loss_reduction)
