"""Tiny actor and critic whose outputs the DAMAC tests control exactly.

* :class:`ObsLogits`: ``logits = scale * obs[..., :A]``; the observation carries the policy's logits,
  so a test writes pi(. | o_i) straight into the batch.
* :class:`AgentLogits`: ``logits[i] = theta[i]`` for every state (one softmax policy per agent).
* :class:`TableCritic`: ``Q[b, i, u] = scale * (T[i, u] * obs[b, i, -1] + sum_{j != i} S[i, j, u_j])``.

Only the ``scale`` entries (and ``theta``) are parameters, so target copies can be made to differ
from the current parameters by rescaling them.
"""
from __future__ import annotations

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import ProbabilisticActor

OBS = ("agents", "observation")
ACTION = ("agents", "action")


class ObsLogits(nn.Module):
    def __init__(self, n_actions: int, scale: float = 1.0):
        super().__init__()
        self.n_actions = n_actions
        self.scale = nn.Parameter(torch.tensor(float(scale)))

    def forward(self, obs):
        return self.scale * obs[..., : self.n_actions]


class AgentLogits(nn.Module):
    def __init__(self, theta: torch.Tensor):
        super().__init__()
        self.theta = nn.Parameter(theta.clone().float())  # [n, A]

    def forward(self, obs):
        return self.theta.expand(*obs.shape[:-1], self.theta.shape[-1])


class TableCritic(nn.Module):
    def __init__(self, T: torch.Tensor, S: torch.Tensor, scale: float = 1.0):
        super().__init__()
        self.register_buffer("T", T.clone().float())  # [n, A]
        self.register_buffer("S", S.clone().float())  # [n, n, A]; S[i, i] is ignored
        self.scale = nn.Parameter(torch.tensor(float(scale)))

    def forward(self, obs, action):
        n, A = self.T.shape
        mask = 1.0 - torch.eye(n)
        one_hot = torch.nn.functional.one_hot(action, A).float()  # [*B, n, A]
        cross = torch.einsum("ij,ija,...ja->...i", mask, self.S, one_hot)  # sum_{j != i} S[i, j, u_j]
        return self.scale * (self.T * obs[..., -1:] + cross.unsqueeze(-1))


def probabilistic_actor(module: nn.Module) -> ProbabilisticActor:
    return ProbabilisticActor(
        TensorDictModule(module, in_keys=[OBS], out_keys=[("agents", "logits")]),
        in_keys=[("agents", "logits")],
        out_keys=[ACTION],
        distribution_class=torch.distributions.Categorical,
        return_log_prob=True,
    )


def table_critic(T, S, scale=1.0) -> TensorDictModule:
    return TensorDictModule(
        TableCritic(T, S, scale), in_keys=[OBS, ACTION], out_keys=[("agents", "action_value")]
    )


def transitions(obs, action, next_obs, reward, terminated, truncated=None, lambda_now=None, lambda_next=None):
    """A flat batch ``[B]`` with the env's keys; lambda entries only where given."""
    B, n = action.shape
    truncated = torch.zeros_like(terminated) if truncated is None else truncated
    agents = {"observation": obs, "action": action}
    next_agents = {"observation": next_obs, "reward": reward}
    if lambda_now is not None:
        agents["lambda"] = lambda_now
    if lambda_next is not None:
        next_agents["lambda"] = lambda_next
    return TensorDict(
        {
            "agents": TensorDict(agents, [B, n]),
            "next": TensorDict(
                {
                    "agents": TensorDict(next_agents, [B, n]),
                    "done": terminated | truncated,
                    "terminated": terminated,
                    "truncated": truncated,
                },
                [B],
            ),
        },
        [B],
    )
