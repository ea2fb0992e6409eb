"""COMA (Foerster et al., AAAI 2018), on-policy, as pymarl's ``coma_learner`` trains it:
:class:`~torchrl_damac.COMALoss` on fresh batches of whole episodes."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import torch
from torchrl.objectives import HardUpdate

from ..modules import make_actor, make_critic
from ..objectives import COMALoss
from .base import AlgoConfig, Algorithm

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
                raise ValueError(f"config algo.{key}={getattr(self, key)!r} is not allowed: must be in [0, 1]")
        for key in ("epsilon_anneal_steps", "critic_epochs", "critic_minibatches", "target_update_interval"):
            if getattr(self, key) < 1:
                raise ValueError(f"config algo.{key}={getattr(self, key)!r} is not allowed: must be >= 1")


class Coma(Algorithm):
    """COMA: one fresh batch of whole episodes per update; TD(lambda) targets from the target critic,
    ``critic_epochs x critic_minibatches`` critic steps, then one policy step on the whole batch with the
    updated critic; the target critic is copied every ``target_update_interval`` critic steps.
    ``beta`` shapes the training rewards."""

    config_class = ComaConfig
    on_policy = True
    title = "COMA"

    def __init__(self, cfg: ComaConfig, n_agents, obs_dim, n_actions, device="cpu"):
        super().__init__(cfg, n_agents, obs_dim, n_actions, device)
        net = dict(share_params=cfg.share_params, num_cells=cfg.hidden, depth=cfg.depth, device=self.device)
        self.actor = make_actor(n_agents, obs_dim, n_actions, epsilon=cfg.epsilon_start, **net)
        self._mixing = self.actor.module[0].module[1]
        self.loss = COMALoss(self.actor, make_critic(n_agents, obs_dim, n_actions, **net), gamma=cfg.gamma,
                             lmbda=cfg.lmbda, entropy_coeff=cfg.entropy_coeff)
        self.optimisers = {"actor": self._adam(self.loss.actor_network_params.values(True, True), cfg.lr_actor),
                           "critic": self._adam(self.loss.qvalue_network_params.values(True, True), cfg.lr_critic)}
        self.target_copy = HardUpdate(self.loss, value_network_update_interval=1)  # called every K steps
        self.critic_steps = 0

    def schedule(self) -> str:
        c = self.cfg
        return (f"each batch of env.num_envs whole episodes, once: {c.critic_epochs} x {c.critic_minibatches} "
                f"critic steps, then 1 policy step; target copy every {c.target_update_interval} critic steps")

    def epsilon(self, env_steps: int) -> float:
        c = self.cfg
        frac = min(1.0, env_steps / c.epsilon_anneal_steps)
        return c.epsilon_start + frac * (c.epsilon_finish - c.epsilon_start)

    def set_env_steps(self, env_steps: int) -> None:
        super().set_env_steps(env_steps)
        self._mixing.set_epsilon(self.epsilon(env_steps))

    def update(self, batch) -> dict:
        c = self.cfg
        self.loss.compute_value_target(batch)
        flat = batch.reshape(-1)
        critic_params = list(self.loss.qvalue_network_params.values(True, True))
        losses_q, td_errors = [], []
        for _ in range(c.critic_epochs):
            for index in torch.randperm(flat.shape[0], device=flat.device).chunk(c.critic_minibatches):
                loss_q, meta = self.loss.qvalue_loss(flat[index])
                self._step("critic", loss_q, critic_params, self.critic_max_grad_norm)
                self.critic_steps += 1
                if self.critic_steps % c.target_update_interval == 0:
                    self.target_copy.step()
                losses_q.append(loss_q.detach())
                td_errors.append(meta["td_error"].abs().mean())
        loss_actor, actor_meta = self.loss.actor_loss(flat)
        self._step("actor", loss_actor, self.loss.actor_network_params.values(True, True), c.max_grad_norm)
        # 0-d tensors on the device (read once per logged episode by the Trainer)
        return {"gradient_steps": len(losses_q) + 1, "loss_actor": loss_actor.detach(),
                "loss_qvalue": torch.stack(losses_q).mean(), "td_error": torch.stack(td_errors).mean(),
                "advantage": actor_meta["advantage"].mean(), "entropy": actor_meta["entropy"].mean(),
                "epsilon": float(self._mixing.epsilon)}

    def _extra_state(self) -> dict:
        return {**super()._extra_state(), "critic_steps": self.critic_steps}

    def _load_extra_state(self, extra: dict) -> None:
        super()._load_extra_state(extra)
        self.critic_steps = int(extra.get("critic_steps", 0))
