"""MAPPO (Yu et al., "The Surprising Effectiveness of PPO in Cooperative Multi-Agent Games", NeurIPS
2022 Datasets and Benchmarks) through TorchRL's own ``MAPPOLoss`` and ``MultiAgentGAE``, set up the way
TorchRL's multi-agent MAPPO example is: a shared decentralised actor and a centralised value network
(one shared MLP on all agents' observations), GAE over each fresh batch of whole episodes, then
``epochs`` passes of ``minibatches`` clipped-PPO steps."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import MultiAgentMLP
from torchrl.objectives.multiagent import MAPPOLoss

from ..modules import make_actor
from .base import AlgoConfig, Algorithm

__all__ = ["Mappo", "MappoConfig", "make_centralised_value"]


@dataclass
class MappoConfig(AlgoConfig):
    """MAPPO's hyperparameters (``conf/algo/mappo.yaml`` says where each comes from)."""

    name: str = "mappo"
    beta: float = 0.0  # the method without lambda; beta > 0 shapes its training rewards
    lr_actor: float = 5e-4  # one Adam over actor and critic (MAPPO paper, MPE: 7e-4)
    lr_critic: float = 5e-4  # unused when equal to lr_actor (one optimiser); kept for the shared schema
    share_params: bool = True  # MAPPO and TorchRL's example share the actor across agents
    gae_lambda: float = 0.95  # MAPPO paper (TorchRL's example: 0.9)
    clip_epsilon: float = 0.2
    entropy_coeff: float = 0.01  # MAPPO paper (TorchRL's example: 0)
    epochs: int = 10  # passes over each fresh batch (MAPPO paper, MPE: 10-15)
    minibatches: int = 4  # minibatches per pass
    critic_coeff: float = 1.0
    max_grad_norm: Optional[float] = 10.0  # MAPPO paper (TorchRL's example: 40)

    def validate(self) -> None:
        super().validate()
        if not 0 <= self.gae_lambda <= 1:
            raise ValueError(f"config algo.gae_lambda={self.gae_lambda!r} is not allowed: must be in [0, 1]")
        if not self.clip_epsilon > 0:
            raise ValueError(f"config algo.clip_epsilon={self.clip_epsilon!r} is not allowed: must be > 0")
        for key in ("epochs", "minibatches"):
            if getattr(self, key) < 1:
                raise ValueError(f"config algo.{key}={getattr(self, key)!r} is not allowed: must be >= 1")


def make_centralised_value(n_agents: int, obs_dim: int, *, num_cells: int = 128, depth: int = 2,
                           device="cpu", group: str = "agents") -> TensorDictModule:
    """MAPPO's centralised critic: one shared MLP on all agents' observations, reading
    ``(group, "observation")`` ``[*B, n, o]`` and writing ``(group, "state_value")`` ``[*B, n, 1]``
    (the same value for every agent, as TorchRL's ``MultiAgentMLP(centralized=True, share_params=True)``)."""
    net = MultiAgentMLP(n_agent_inputs=obs_dim, n_agent_outputs=1, n_agents=n_agents, centralized=True,
                        share_params=True, depth=depth, num_cells=num_cells, activation_class=nn.LeakyReLU,
                        device=device)
    return TensorDictModule(net, in_keys=[(group, "observation")], out_keys=[(group, "state_value")])


class Mappo(Algorithm):
    """MAPPO with TorchRL's ``MAPPOLoss``; ``beta`` shapes the training rewards."""

    config_class = MappoConfig
    on_policy = True
    title = "MAPPO"
    no_replicas_reason = ("TorchRL's MAPPOLoss normalises the advantage and averages over the whole batch, and "
                          "its centralised value network has no replica dimension")

    def __init__(self, cfg: MappoConfig, n_agents, obs_dim, n_actions, device="cpu", replicas: int = 1):
        super().__init__(cfg, n_agents, obs_dim, n_actions, device, replicas)
        self.actor = make_actor(n_agents, obs_dim, n_actions, share_params=cfg.share_params, num_cells=cfg.hidden,
                                depth=cfg.depth, device=self.device)
        critic = make_centralised_value(n_agents, obs_dim, num_cells=cfg.hidden, depth=cfg.depth, device=self.device)
        self.loss = MAPPOLoss(self.actor, critic, clip_epsilon=cfg.clip_epsilon, entropy_coeff=cfg.entropy_coeff,
                              critic_coeff=cfg.critic_coeff, normalize_advantage=True)
        self.loss.set_keys(reward=("agents", "reward"), action=("agents", "action"),
                           sample_log_prob=("agents", "action_log_prob"), value=("agents", "state_value"),
                           done="done", terminated="terminated")
        self.loss.make_value_estimator(gamma=cfg.gamma, lmbda=cfg.gae_lambda)  # the default: MultiAgentGAE
        self.optimisers = {"actor_critic": self._adam(self.loss.parameters(), cfg.lr_actor)}

    def schedule(self) -> str:
        return (f"each batch of env.num_envs whole episodes, once: GAE, then {self.cfg.epochs} epochs x "
                f"{self.cfg.minibatches} clipped-PPO minibatch steps")

    def update(self, batch) -> dict:
        c = self.cfg
        with torch.no_grad():
            self.loss.value_estimator(batch, params=self.loss.critic_network_params,
                                      target_params=self.loss.target_critic_network_params)
        flat = batch.reshape(-1)
        params = list(self.loss.parameters())
        logs = []
        for _ in range(c.epochs):
            for index in torch.randperm(flat.shape[0], device=flat.device).chunk(c.minibatches):
                out = self.loss(flat[index])
                total = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
                self._step("actor_critic", total, params, c.max_grad_norm)
                logs.append(torch.stack([out[k].detach() for k in ("loss_objective", "loss_critic", "entropy")]))
        means = torch.stack(logs).mean(0)  # on the device; read once per logged episode by the Trainer
        return {"gradient_steps": len(logs), "loss_actor": means[0], "loss_qvalue": means[1], "entropy": means[2],
                "advantage": batch.get("advantage").mean()}
