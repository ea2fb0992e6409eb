"""COMA (Foerster et al., AAAI 2018), on-policy, as pymarl's ``coma_learner`` trains it:
:class:`~torchrl_damac.COMALoss` on fresh batches of whole episodes.

Departures from pymarl and epymarl (``conf/algo/coma.yaml`` says them beside each key):

* each agent learns from its own reward ``r_i`` (the scenarios' rewards are individual); pymarl's and
  epymarl's COMA are written for one common team reward;
* the critic steps on ``critic_minibatches`` random minibatches of the batch's transitions, where pymarl
  takes one step per time step in reverse time order;
* the critic loss is the sum over agents of the squared TD(lambda) errors, ``n`` times pymarl's mean, under
  the same gradient clip of 10 (Adam's step does not depend on the loss's scale; the clip acts sooner);
* the hyperparameters are the paper's shared ones where the paper says so (Adam, lr 1e-3, 128 units).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import torch
from torchrl.objectives import HardUpdate

from ..modules import make_actor, make_critic
from ..objectives import COMALoss
from .base import AlgoConfig, Algorithm, update_diagnostics

__all__ = ["Coma", "ComaConfig"]


@dataclass
class ComaConfig(AlgoConfig):
    """COMA's hyperparameters (``conf/algo/coma.yaml`` says where each comes from)."""

    name: str = "coma"
    beta: float = 0.0  # the method without lambda; beta > 0 shapes its training rewards
    lr_actor: float = 1e-3  # the paper's shared setting (pymarl: lr 0.0005)
    lr_critic: float = 1e-3  # the paper's shared setting (pymarl: critic_lr 0.0005)
    lmbda: float = 0.8  # TD(lambda) of the critic target
    entropy_coeff: float = 0.0  # pymarl 0, epymarl 0.001
    epsilon_start: float = 0.5  # epsilon-mixed exploration, annealed linearly...
    epsilon_finish: float = 0.01
    epsilon_anneal_steps: int = 100_000  # ...over this many env steps (counted across rollouts)
    critic_epochs: int = 1  # passes over each fresh batch for the critic
    critic_minibatches: int = 200  # critic steps per pass (pymarl: one per time step of the batch)
    target_update_interval: int = 200  # critic steps between hard copies to the target critic (pymarl: 200)
    max_grad_norm: Optional[float] = 10.0  # pymarl: grad_norm_clip 10

    def validate(self) -> None:
        super().validate()
        if not 0 <= self.lmbda <= 1:
            raise ValueError(f"config algo.lmbda={self.lmbda!r} is not allowed: must be in [0, 1]")
        for key in ("epsilon_start", "epsilon_finish"):
            if not 0 <= getattr(self, key) <= 1:
                raise ValueError(f"config algo.{key}={getattr(self, key)!r} is not allowed: "
                                 "must be in [0, 1]")
        for key in ("epsilon_anneal_steps", "critic_epochs", "critic_minibatches", "target_update_interval"):
            if getattr(self, key) < 1:
                raise ValueError(f"config algo.{key}={getattr(self, key)!r} is not allowed: must be >= 1")


class Coma(Algorithm):
    """COMA: one fresh batch of whole episodes per update; TD(lambda) targets from the target critic,
    ``critic_epochs x critic_minibatches`` critic steps, then one policy step on the whole batch with the
    updated critic. The target critic is a copy of the critic taken right after critic steps K, 2K, 3K,
    ... (K = ``target_update_interval``; steps counted over the whole run by ``critic_steps``, which the
    checkpoint keeps, so a resumed run copies at the same steps as an unbroken one). ``beta`` shapes the
    training rewards."""

    config_class = ComaConfig
    on_policy = True
    title = "COMA"
    supports_replicas = True

    def __init__(self, cfg: ComaConfig, n_agents, obs_dim, n_actions, device="cpu", replicas: int = 1):
        super().__init__(cfg, n_agents, obs_dim, n_actions, device, replicas)
        self.actor = make_actor(n_agents, obs_dim, n_actions, spec=self.networks, epsilon=cfg.epsilon_start)
        self._mixing = self.actor.module[0].module[1]
        self.loss = COMALoss(self.actor, make_critic(n_agents, obs_dim, n_actions, spec=self.networks),
                             gamma=cfg.gamma, lmbda=cfg.lmbda, entropy_coeff=cfg.entropy_coeff,
                             reduction=self.layout.loss_reduction)  # reduced per replica in update
        self.optimisers = {"actor": self._adam(self.loss.actor_network_params.values(True, True),
                                               cfg.lr_actor),
                           "critic": self._adam(self.loss.qvalue_network_params.values(True, True),
                                                cfg.lr_critic)}
        # TorchRL's HardUpdate copies when its own counter, counting calls from 0, equals the interval, so
        # interval K would copy at calls K+1, 2K+2, ... (1: every second call) and its counter is not in the
        # checkpoint. Interval 0 copies on every call: update() calls it when critic_steps % K == 0, so the
        # copies fall at critic steps K, 2K, ... counted by the checkpointed critic_steps (exact on resume).
        self.target_copy = HardUpdate(self.loss, value_network_update_interval=0)
        self.critic_steps = 0

    def schedule(self) -> str:
        c = self.cfg
        return (f"each batch of env.num_envs whole episodes, once: {c.critic_epochs} x "
                f"{c.critic_minibatches} critic steps, then 1 policy step; target copy every "
                f"{c.target_update_interval} critic steps")

    def epsilon(self, env_steps: int) -> float:
        c = self.cfg
        frac = min(1.0, env_steps / c.epsilon_anneal_steps)
        return c.epsilon_start + frac * (c.epsilon_finish - c.epsilon_start)

    def set_env_steps(self, env_steps: int) -> None:
        super().set_env_steps(env_steps)
        self._mixing.set_epsilon(self.epsilon(env_steps))

    def _minibatches(self, rows: int, device) -> list[torch.Tensor]:
        """One pass's critic minibatches: row indices of the flat batch ``[rows]``, a random permutation cut
        into ``critic_minibatches`` chunks (:meth:`ReplicaLayout.minibatches`: with replicas, every replica
        permutes its own rows and each chunk holds the same number of rows of every replica)."""
        return self.layout.minibatches(rows, self.cfg.critic_minibatches, device)

    def update(self, batch) -> dict:
        c = self.cfg
        # a mean over all entries, or over each replica's (dim 0 is replica-major): [R*B, ...] -> [R]
        mean, spread = self.layout.mean, self.layout.std
        self.loss.compute_value_target(batch)
        flat = batch.reshape(-1)
        critic_params = list(self.loss.qvalue_network_params.values(True, True))
        losses_q, critic_diagnostics = [], []
        for _ in range(c.critic_epochs):
            for index in self._minibatches(flat.shape[0], flat.device):
                loss_q, meta = self.loss.qvalue_loss(flat[index])
                loss_q = mean(loss_q)  # each replica's own mean; their sum steps every replica alone
                self._step("critic", loss_q.sum(), critic_params, self.critic_max_grad_norm)
                self.critic_steps += 1
                if self.critic_steps % c.target_update_interval == 0:  # critic steps K, 2K, 3K, ...
                    self.target_copy.step()  # interval 0: copies the critic now
                losses_q.append(loss_q.detach())
                critic_diagnostics.append(update_diagnostics(meta, {}, mean, spread))
        loss_actor, actor_meta = self.loss.actor_loss(flat)
        loss_actor = mean(loss_actor)
        self._step("actor", loss_actor.sum(), self.loss.actor_network_params.values(True, True),
                   c.max_grad_norm)
        # tensors on the device, 0-d ([R] for replicas), read once per logged episode by the Trainer
        critic = {k: torch.stack([d[k] for d in critic_diagnostics]).mean(0) for k in critic_diagnostics[0]}
        return {"gradient_steps": len(losses_q) + 1, "loss_actor": loss_actor.detach(),
                "loss_qvalue": torch.stack(losses_q).mean(0), **critic,
                **update_diagnostics({}, actor_meta, mean, spread),
                "epsilon": float(self._mixing.epsilon)}

    def _extra_state(self) -> dict:
        return {**super()._extra_state(), "critic_steps": self.critic_steps}

    def _load_extra_state(self, extra: dict) -> None:
        super()._load_extra_state(extra)
        self.critic_steps = int(extra.get("critic_steps", 0))
