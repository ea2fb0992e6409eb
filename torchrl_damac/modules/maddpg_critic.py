"""MADDPG's critics: one per agent, on all observations and a joint one-hot action (Lowe et al. 2017).

Row i of the input is ``[o_1 | ... | o_n | a^(i)_1 | ... | a^(i)_n]``: every agent's observation and
the joint action agent i's critic is asked about (``a^(i)`` may differ between rows: in the actor
step, row i carries agent i's own sampled action). One parameter set per agent, two hidden layers of
128 with leaky ReLU, one output: ``Q_i``.
"""
from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule
from torch import nn

from .actor import _check_positive_int
from .batched_mlp import BatchedMultiAgentMLP
from .spec import NetworkSpec

__all__ = ["MADDPGCritic", "make_maddpg_critic"]


class MADDPGCritic(nn.Module):
    """``Q_i(o, a^(i))`` for every agent i.

    Shapes:
        ``forward(observation [*B, n, o], joint_action [*B, n, n*A]) -> [*B, n, 1]``.
    """

    def __init__(self, n_agents: int, obs_dim: int, n_actions: int = 5, *, num_cells: int = 128,
                 depth: int = 2, device: torch.device | str = "cpu", replicas: int = 1):
        super().__init__()
        self.n_agents = _check_positive_int("n_agents", n_agents)
        self.obs_dim = _check_positive_int("obs_dim", obs_dim)
        self.n_actions = _check_positive_int("n_actions", n_actions)
        self.mlp = BatchedMultiAgentMLP(
            n_agent_inputs=n_agents * (obs_dim + n_actions), n_agent_outputs=1, n_agents=n_agents,
            centralized=False, share_params=False, depth=_check_positive_int("depth", depth),
            num_cells=_check_positive_int("num_cells", num_cells), activation_class=nn.LeakyReLU,
            device=torch.device(device), replicas=replicas,
        )

    def forward(self, observation: torch.Tensor, joint_action: torch.Tensor) -> torch.Tensor:
        *batch, n, o = observation.shape
        if (n, o) != (self.n_agents, self.obs_dim):
            raise ValueError(f"observation must have shape [*B, {self.n_agents}, {self.obs_dim}], "
                             f"got {list(observation.shape)}")
        if tuple(joint_action.shape) != (*batch, n, n * self.n_actions):
            raise ValueError(f"joint_action must have shape {[*batch, n, n * self.n_actions]} "
                             "(row i: the joint one-hot action for agent i's critic), "
                             f"got {list(joint_action.shape)}")
        joint_obs = observation.reshape(*batch, 1, n * o).expand(*batch, n, n * o)
        return self.mlp(torch.cat((joint_obs, joint_action), -1))  # [*B, n, 1]


def make_maddpg_critic(n_agents: int, obs_dim: int, n_actions: int = 5, *, spec: NetworkSpec | None = None,
                       num_cells: int = 128, depth: int = 2, device: torch.device | str = "cpu",
                       group: str = "agents", replicas: int = 1) -> TensorDictModule:
    """:class:`MADDPGCritic` reading ``(group, "observation")`` and ``(group, "joint_action")``, writing
    ``(group, "state_action_value")`` ``[*B, n, 1]`` (the ``qvalue_network`` of
    :class:`~torchrl_damac.objectives.MADDPGLoss`).
    ``replicas=R``: R independent copies side by side, on a replica-major batch (see
    :class:`~torchrl_damac.modules.batched_mlp.BatchedMultiAgentMLP`).
    ``spec`` (a :class:`~torchrl_damac.modules.NetworkSpec`): ``num_cells``, ``depth``, ``device`` and
    ``replicas`` as one value, in place of those keywords; the critics are always one per agent, in float32
    (the spec's ``share_params`` and ``compute_dtype`` are the actor's)."""
    spec = NetworkSpec.resolve(spec, "make_maddpg_critic", num_cells=num_cells, depth=depth, device=device,
                               replicas=replicas)
    critic = MADDPGCritic(n_agents, obs_dim, n_actions, num_cells=spec.num_cells, depth=spec.depth,
                          device=spec.device, replicas=spec.replicas)
    return TensorDictModule(critic, in_keys=[(group, "observation"), (group, "joint_action")],
                            out_keys=[(group, "state_action_value")])
