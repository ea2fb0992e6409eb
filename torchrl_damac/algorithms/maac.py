"""MAAC (Iqbal and Sha, "Actor-Attention-Critic for Multi-Agent Reinforcement Learning", ICML 2019):
:class:`~torchrl_damac.DAMACLoss` on the attention critic with ``beta = 0`` and MAAC's own details.

MAAC is the same counterfactual actor-critic as DAMAC (the paper built DAMAC on it and shares its
hyperparameters); what differs is the critic and a handful of details, each an option here:

* the attention critic (:func:`~torchrl_damac.modules.make_attention_critic`), with BatchNorm-style
  standardisation of its inputs (``input_norm``) and MAAC's attention regulariser, ``1e-3`` times the
  mean square of the raw attention logits ``q_i . k_j`` (before the softmax's ``1 / sqrt(d)``);
* the soft actor-critic terms at temperature ``1 / reward_scale`` = ``entropy_coeff`` 0.01 (entropy
  bonus in the actor loss, ``+ c_H H(pi_target(o'))`` in the bootstrap; MAAC writes the same gradient
  as ``log pi * sg(log pi / reward_scale - A)``, and samples ``-log pi_target(a')`` where we take its
  expectation, the entropy);
* the ``1e-3 * mean(logits^2)`` regulariser on the policies' raw logits;
* per-agent reward normalisation of every replay sample by the buffer's mean and std;
* gradient clipping (critic ``10 * n_agents``, each agent's policy at 0.5 alone: ``clip_per_agent``) and the
  critic's Adam weight decay 1e-3.

Where we differ from the reference (``conf/algo/maac.yaml`` says each beside its key):

* MAAC's policies also standardise their inputs with BatchNorm (running statistics in eval mode during
  rollouts); our actors have no input normalisation, as DAMAC's, so that MAAC and DAMAC differ only in
  the critic and the options above;
* the soft target's entropy term is discounted with the value, ``y = r + gamma (Q' + c_H H(pi'))``; the
  reference adds ``-log pi'(a') / reward_scale`` undiscounted (at most ``(1 - gamma) c_H ln 5 = 1.6e-4``
  apart per step);
* the attention critic's shared parameters get the summed gradient of the agents' losses, where the
  reference scales it by ``1 / n``: Adam's step does not depend on that scale, the clip and the weight
  decay's relative weight do;
* in "MAAC + lambda" the utility is added to the *normalised* rewards, so relative to the rewards' spread
  it weighs about 5x less than in DAMAC, which does not normalise.

``algo=maac algo.beta=1`` is "MAAC + lambda": the utility enters the loss exactly as in DAMAC.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from ..modules import make_attention_critic
from .damac import Damac, DamacConfig

__all__ = ["Maac", "MaacConfig"]


@dataclass
class MaacConfig(DamacConfig):
    """MAAC's hyperparameters (its ``main.py`` defaults; ``conf/algo/maac.yaml``)."""

    name: str = "maac"
    beta: float = 0.0
    entropy_coeff: float = 0.01  # 1 / reward_scale, reward_scale = 100
    heads: int = 4  # attention heads
    attention_reg_coeff: float = 1e-3
    logits_reg_coeff: float = 1e-3
    input_norm: bool = True
    normalise_rewards: bool = True
    max_grad_norm: Optional[float] = 0.5  # the policies' clip
    clip_per_agent: bool = True  # each agent's policy alone, as the reference
    critic_max_grad_norm: Optional[float] = None  # None: 10 * n_agents, as MAAC
    critic_weight_decay: float = 1e-3

    def validate(self) -> None:
        super().validate()
        if self.hidden % self.heads:
            raise ValueError(f"config algo.heads={self.heads} is not allowed: "
                             f"it must divide algo.hidden={self.hidden}")
        for key in ("attention_reg_coeff", "logits_reg_coeff", "critic_weight_decay"):
            if getattr(self, key) < 0:
                raise ValueError(f"config algo.{key}={getattr(self, key)!r} is not allowed: must be >= 0")


class Maac(Damac):
    """MAAC: DAMACLoss on the attention critic, with MAAC's regularisers, normalisation and clipping."""

    config_class = MaacConfig
    title = "MAAC"
    supports_replicas = True

    def _build_critic(self):
        # the spec's num_cells, device and replicas (the attention critic computes in float32)
        return make_attention_critic(self.n_agents, self.obs_dim, self.n_actions, spec=self.networks,
                                     heads=self.cfg.heads, input_norm=self.cfg.input_norm)

    def _loss_options(self) -> dict:
        return {"attention_reg_coeff": self.cfg.attention_reg_coeff,
                "logits_reg_coeff": self.cfg.logits_reg_coeff}

    def _critic_weight_decay(self) -> float:
        return self.cfg.critic_weight_decay

    @property
    def critic_max_grad_norm(self) -> Optional[float]:
        c = self.cfg
        return c.critic_max_grad_norm if c.critic_max_grad_norm is not None else 10.0 * self.n_agents
