"""MAPPO (Yu et al., "The Surprising Effectiveness of PPO in Cooperative Multi-Agent Games", NeurIPS
2022 Datasets and Benchmarks) through TorchRL's own ``MAPPOLoss`` and ``MultiAgentGAE``: a decentralised
actor and a centralised value network, GAE over each fresh batch of whole episodes, then ``epochs``
passes of ``minibatches`` clipped-PPO steps.

Our rewards are per agent (own distance, own collisions, plus the shared at-goal count), so the value
network comes in two modes (``algo.value``):

``per_agent`` (default)
    a centralised critic with one value per agent, ``V_i(o_1, ..., o_n)``, fitted to agent i's own
    return: ``MultiAgentGAE`` passes per-agent rewards ``("next", "agents", "reward")`` ``[*B, n, 1]``
    through unchanged and broadcasts the root ``done``/``terminated`` ``[*B, 1]`` over agents, so
    agent i's advantage is the GAE of its own reward and its own value. With ``algo.share_params``
    (the default) one MLP serves all agents and reads the MAPPO paper's agent-specific global state,
    ``[o_1 | ... | o_n | o_i | 1h(i)]``; without it each agent has its own MLP on ``[o_1 | ... | o_n]``
    (TorchRL's ``MultiAgentMLP(centralized=True, share_params=False)``).
``team``
    TorchRL's MAPPO example as is (it assumes team rewards): one shared MLP on all observations, the
    same value for every agent (``MultiAgentMLP(centralized=True, share_params=True)``). For that value
    to be consistent, GAE is run on the team reward, the agents' mean reward ``mean_i r_i`` (written to
    ``("next", "team_reward")`` ``[*B, 1]`` of each batch): every agent gets the team advantage and
    learns to maximise the team's return (the evaluated return, summed over agents, is n times it).

Where we depart from the MAPPO paper (``conf/algo/mappo.yaml``): one Adam for actor and critic (the paper:
one each), and MAPPOLoss's smooth-L1 value loss (the paper's Huber loss) without the paper's value
normalisation."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import MultiAgentMLP
from torchrl.objectives.multiagent import MAPPOLoss

from ..modules import make_actor
from ..modules.batched_mlp import BatchedMultiAgentMLP
from .base import AlgoConfig, Algorithm

__all__ = ["AgentSpecificState", "Mappo", "MappoConfig", "VALUE_MODES", "make_centralised_value"]

#: algo.value: one value per agent on its own reward, or one team value on the agents' mean reward
VALUE_MODES = ("per_agent", "team")
#: where update() writes the team reward of algo.value=team (under "next")
TEAM_REWARD_KEY = "team_reward"


@dataclass
class MappoConfig(AlgoConfig):
    """MAPPO's hyperparameters (``conf/algo/mappo.yaml`` says where each comes from)."""

    name: str = "mappo"
    beta: float = 0.0  # the method without lambda; beta > 0 shapes its training rewards
    lr_actor: float = 5e-4  # one Adam over actor and critic (MAPPO paper, MPE: 7e-4)
    lr_critic: float = 5e-4  # unused when equal to lr_actor (one optimiser); kept for the shared schema
    share_params: bool = True  # one actor (and, algo.value=per_agent, one critic) for all agents
    # per_agent: V_i(o) on agent i's own reward; team: one V(o) for all, on the agents' mean reward
    value: str = "per_agent"
    gae_lambda: float = 0.95  # MAPPO paper (TorchRL's example: 0.9)
    clip_epsilon: float = 0.2
    entropy_coeff: float = 0.01  # MAPPO paper (TorchRL's example: 0)
    epochs: int = 10  # passes over each fresh batch (MAPPO paper, MPE: 10-15)
    minibatches: int = 4  # minibatches per pass
    critic_coeff: float = 1.0
    max_grad_norm: Optional[float] = 10.0  # MAPPO paper (TorchRL's example: 40)

    def validate(self) -> None:
        super().validate()
        if self.value not in VALUE_MODES:
            raise ValueError(f"config algo.value={self.value!r} is not allowed: {' or '.join(VALUE_MODES)}")
        if not 0 <= self.gae_lambda <= 1:
            raise ValueError(f"config algo.gae_lambda={self.gae_lambda!r} is not allowed: must be in [0, 1]")
        if not self.clip_epsilon > 0:
            raise ValueError(f"config algo.clip_epsilon={self.clip_epsilon!r} is not allowed: must be > 0")
        for key in ("epochs", "minibatches"):
            if getattr(self, key) < 1:
                raise ValueError(f"config algo.{key}={getattr(self, key)!r} is not allowed: must be >= 1")


class AgentSpecificState(nn.Module):
    """Each agent's critic input from all observations ``[*B, n, o]``: row i is
    ``[o_1 | ... | o_n | o_i | 1h(i)]`` ``[*B, n, n*o + o + n]`` (the MAPPO paper's agent-specific global
    state, so that one shared network gives each agent its own value), or ``[o_1 | ... | o_n]``
    ``[*B, n, n*o]`` with ``agent_specific=False`` (for one network per agent)."""

    def __init__(self, n_agents: int, agent_specific: bool = True):
        super().__init__()
        self.n_agents = n_agents
        self.agent_specific = agent_specific

    @staticmethod
    def n_features(n_agents: int, obs_dim: int, agent_specific: bool = True) -> int:
        return n_agents * obs_dim + ((obs_dim + n_agents) if agent_specific else 0)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        *batch, n, o = observation.shape
        if n != self.n_agents:
            raise ValueError(f"observation must have shape [*B, {self.n_agents}, obs_dim], "
                             f"got {list(observation.shape)}")
        joint = observation.reshape(*batch, 1, n * o).expand(*batch, n, n * o)
        if not self.agent_specific:
            return joint
        eye = torch.eye(n, dtype=observation.dtype, device=observation.device).expand(*batch, n, n)
        return torch.cat((joint, observation, eye), dim=-1)


def make_centralised_value(n_agents: int, obs_dim: int, *, num_cells: int = 128, depth: int = 2,
                           device="cpu", group: str = "agents", value: str = "per_agent",
                           share_params: bool = True) -> TensorDictModule:
    """MAPPO's centralised critic, reading ``(group, "observation")`` ``[*B, n, o]`` (all agents') and
    writing ``(group, "state_value")`` ``[*B, n, 1]``.

    Args:
        value: ``"per_agent"``: row i is agent i's own value ``V_i(o)`` (one shared MLP on the
            agent-specific state :class:`AgentSpecificState` if ``share_params``, else one MLP per agent
            on the joint observation); ``"team"``: one shared MLP on the joint observation, its value
            expanded to every agent (TorchRL's ``MultiAgentMLP(centralized=True, share_params=True)``).
        share_params: with ``value="per_agent"``: one network for all agents or one each (ignored by "team").
    """
    if value not in VALUE_MODES:
        raise ValueError(f"value={value!r} is not allowed: {' or '.join(VALUE_MODES)}")
    mlp = dict(n_agent_outputs=1, n_agents=n_agents, depth=depth, num_cells=num_cells,
               activation_class=nn.LeakyReLU, device=device)
    if value == "team":
        net = MultiAgentMLP(n_agent_inputs=obs_dim, centralized=True, share_params=True, **mlp)
    else:
        features = AgentSpecificState(n_agents, agent_specific=share_params)
        net = nn.Sequential(features, BatchedMultiAgentMLP(  # rows are already joint: centralized=False
            n_agent_inputs=features.n_features(n_agents, obs_dim, share_params), centralized=False,
            share_params=share_params, **mlp))
    return TensorDictModule(net, in_keys=[(group, "observation")], out_keys=[(group, "state_value")])


class Mappo(Algorithm):
    """MAPPO with TorchRL's ``MAPPOLoss``; ``beta`` shapes the training rewards; ``value`` picks per-agent
    values on per-agent rewards or one team value on the mean reward."""

    config_class = MappoConfig
    on_policy = True
    title = "MAPPO"
    no_replicas_reason = ("TorchRL's MAPPOLoss normalises the advantage and averages over the whole batch, "
                          "and its centralised value network has no replica dimension")

    def __init__(self, cfg: MappoConfig, n_agents, obs_dim, n_actions, device="cpu", replicas: int = 1):
        super().__init__(cfg, n_agents, obs_dim, n_actions, device, replicas)
        nets = self.networks
        self.actor = make_actor(n_agents, obs_dim, n_actions, spec=nets)
        critic = make_centralised_value(n_agents, obs_dim, num_cells=nets.num_cells, depth=nets.depth,
                                        device=nets.device, value=cfg.value, share_params=nets.share_params)
        self.loss = MAPPOLoss(self.actor, critic, clip_epsilon=cfg.clip_epsilon,
                              entropy_coeff=cfg.entropy_coeff, critic_coeff=cfg.critic_coeff,
                              normalize_advantage=True)
        # per_agent: each agent's own reward [*B, n, 1]; team: the mean reward [*B, 1], broadcast by
        # MultiAgentGAE
        self.reward_key = TEAM_REWARD_KEY if cfg.value == "team" else ("agents", "reward")
        self.loss.set_keys(reward=self.reward_key, action=("agents", "action"),
                           sample_log_prob=("agents", "action_log_prob"), value=("agents", "state_value"),
                           done="done", terminated="terminated")
        self.loss.make_value_estimator(gamma=cfg.gamma, lmbda=cfg.gae_lambda)  # the default: MultiAgentGAE
        self.optimisers = {"actor_critic": self._adam(self.loss.parameters(), cfg.lr_actor)}

    def schedule(self) -> str:
        return (f"each batch of env.num_envs whole episodes, once: GAE ({self.cfg.value} values), then "
                f"{self.cfg.epochs} epochs x {self.cfg.minibatches} clipped-PPO minibatch steps")

    def advantages(self, batch) -> None:
        """GAE on ``batch`` ``[E, T]`` in place: ``advantage`` and ``value_target`` ``[E, T, n, 1]`` (for
        ``value="team"`` first the team reward ``("next", "team_reward")`` = the agents' mean reward)."""
        if self.cfg.value == "team":
            batch.set(("next", TEAM_REWARD_KEY), batch.get(("next", "agents", "reward")).mean(-2))
        with torch.no_grad():
            self.loss.value_estimator(batch, params=self.loss.critic_network_params,
                                      target_params=self.loss.target_critic_network_params)

    def update(self, batch) -> dict:
        c = self.cfg
        self.advantages(batch)
        with torch.no_grad():
            advantage, target = batch.get("advantage"), batch.get("value_target")
            stats = {"advantage": advantage.mean(), "advantage_abs": advantage.abs().mean(),
                     "advantage_std": advantage.std(),
                     "value_mean": (target - advantage).mean(),  # GAE: target = A + V
                     "target_mean": target.mean()}
        flat = batch.reshape(-1)
        params = list(self.loss.parameters())
        logs = []
        for _ in range(c.epochs):
            for index in torch.randperm(flat.shape[0], device=flat.device).chunk(c.minibatches):
                out = self.loss(flat[index])
                total = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
                self._step("actor_critic", total, params, c.max_grad_norm)
                logs.append(torch.stack([out[k].detach()
                                         for k in ("loss_objective", "loss_critic", "entropy")]))
        means = torch.stack(logs).mean(0)  # on the device; read once per logged episode by the Trainer
        return {"gradient_steps": len(logs), "loss_actor": means[0], "loss_qvalue": means[1],
                "entropy": means[2], **stats}
