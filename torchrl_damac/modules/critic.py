"""The counterfactual critic of DAMAC (paper section IV, eq. 2-3).

For each agent i the critic ``Q_i(o, u_-i)`` returns one value per own action ``u``::

    Q[b, i, u] = Q_i(o, (u, u_-i))

from all agents' observations ``o = (o_1, ..., o_n)`` and the *other* agents' actions ``u_-i``.
Agent i's own action is not an input ("the input to the critic Q_i does not include the agent's
action u_i so that each critic outputs the Q-value for all actions"), so one forward pass gives both
the value of the taken action (eq. 2) and the counterfactual baseline
``b_i = sum_u pi_i(u | o_i) Q_i(o, (u, u_-i))`` (eq. 3).

Agent i's input row is built with tensor ops, for all agents at once:

    x_i = [ o_1 | ... | o_n | 1h(u_1) | ... | 0 (slot i) | ... | 1h(u_n) ] ( | 1h(i) when shared)

of size ``n*o + n*A`` (``+ n``), and goes through a 2 x 128 leaky-ReLU MLP (paper V-A), one
parameter set per agent (a :class:`~torchrl.modules.MultiAgentMLP`) by default.

With per-agent parameters the forward never builds ``x``: agent i's first layer splits into
``W1[i] x_i = W1_obs[i] o + W1_act[i] a_-i``; the joint observation ``o`` is the same for every
agent, so ``W1_obs[i] o`` for all i is one GEMM ``[n*H, n*o] @ [n*o, B]``, and the others' one-hot
actions add one batched GEMM. :meth:`CounterfactualCritic.forward` equals
``critic.mlp(counterfactual_inputs(o, u, A))`` (tested), at a fraction of the memory traffic.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from tensordict.nn import TensorDictModule
from torch import nn

from .actor import _check_positive_int
from .batched_mlp import BatchedMultiAgentMLP, agent_major_mlp, split_replicas
from .bf16_gemm import bf16_gemms
from .spec import NetworkSpec

__all__ = ["CounterfactualCritic", "counterfactual_inputs", "make_critic"]


def counterfactual_inputs(
    observation: torch.Tensor, action: torch.Tensor, n_actions: int, agent_id: bool = False
) -> torch.Tensor:
    """The per-agent critic inputs ``x_i = [o_1..o_n | 1h(u_j) for j != i, zeros in slot i (| 1h(i))]``.

    Args:
        observation: float ``[*B, n, o]``, every agent's observation.
        action: int64 ``[*B, n]``, every agent's action index in ``[0, n_actions)``.
        n_actions: number of discrete actions ``A``.
        agent_id: append the one-hot agent index (needed when parameters are shared, so that one
            network can still tell the agents apart).

    Returns:
        float ``[*B, n, n*o + n*A (+ n)]``: row i is agent i's input; it does not depend on ``u_i``.
    """
    *batch, n, obs_dim = observation.shape
    if tuple(action.shape) != (*batch, n):
        raise ValueError(
            f"action must have shape {[*batch, n]} (batch, n_agents) to match observation "
            f"{list(observation.shape)}, "
            f"got {list(action.shape)}"
        )
    joint_obs = observation.reshape(*batch, 1, n * obs_dim).expand(*batch, n, n * obs_dim)  # [*B, n, n*o]
    one_hot = F.one_hot(action.long(), n_actions).to(observation.dtype)  # [*B, n, A], row j = 1h(u_j)
    others = torch.ones(n, n, dtype=observation.dtype, device=observation.device)
    others.fill_diagonal_(0.0)  # others[i, j] = 1 if j != i: zeroes agent i's own slot
    # [*B, 1, n, A] * [n, n, 1] -> [*B, n(i), n(j), A]: row i holds 1h(u_j) for j != i, zeros for j = i
    others_actions = (one_hot.unsqueeze(-3) * others.unsqueeze(-1)).reshape(*batch, n, n * n_actions)
    parts = [joint_obs, others_actions]
    if agent_id:
        eye = torch.eye(n, dtype=observation.dtype, device=observation.device)
        parts.append(eye.expand(*batch, n, n))  # [*B, n, n], row i = 1h(i)
    return torch.cat(parts, dim=-1)


class CounterfactualCritic(nn.Module):
    """``Q_i(o, u_-i)`` for every agent i and every own action (paper eq. 2-3, COMA-style critic).

    Args:
        n_agents: number of agents ``n``.
        obs_dim: size ``o`` of one agent's observation.
        n_actions: number of discrete actions ``A``.
        share_params: one network for all agents, with a one-hot agent id appended to its input
            (``True``), or one network per agent (``False``, default).
        num_cells: width of each hidden layer (128 in the paper).
        depth: number of hidden layers (2 in the paper).
        device: device of the parameters.
        compute_dtype: ``None`` (float32) or ``torch.bfloat16`` for the per-agent MLP's GEMMs and
            activations (float32 parameters and output; see :class:`BatchedMultiAgentMLP`).
        replicas: independent copies of the critics side by side: the batch is replica-major and
            replica r's critic reads only replica r's rows (see :class:`BatchedMultiAgentMLP`).

    Shapes:
        ``forward(observation [*B, n, o] float, action [*B, n] int64) -> [*B, n, A] float`` with
        entry ``[b, i, u] = Q_i(o_b, (u, u_-i,b))``. Row i does not depend on ``action[..., i]``.
    """

    def __init__(
        self,
        n_agents: int,
        obs_dim: int,
        n_actions: int = 5,
        *,
        share_params: bool = False,
        num_cells: int = 128,
        depth: int = 2,
        device: torch.device | str = "cpu",
        compute_dtype: torch.dtype | None = None,
        replicas: int = 1,
    ):
        super().__init__()
        self.n_agents = _check_positive_int("n_agents", n_agents)
        self.obs_dim = _check_positive_int("obs_dim", obs_dim)
        self.n_actions = _check_positive_int("n_actions", n_actions)
        if not isinstance(share_params, bool):
            raise TypeError(f"share_params must be a bool, got {share_params!r}")
        self.share_params = share_params
        n_inputs = n_agents * (obs_dim + n_actions) + (n_agents if share_params else 0)
        self.mlp = BatchedMultiAgentMLP(
            n_agent_inputs=n_inputs,
            n_agent_outputs=n_actions,
            n_agents=n_agents,
            centralized=False,  # inputs are already joint: row i is agent i's own counterfactual input
            share_params=share_params,
            depth=_check_positive_int("depth", depth),
            num_cells=_check_positive_int("num_cells", num_cells),
            activation_class=nn.LeakyReLU,
            device=torch.device(device),
            compute_dtype=compute_dtype,
            replicas=replicas,
        )
        self.replicas = replicas

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        if observation.shape[-2:] != (self.n_agents, self.obs_dim):
            raise ValueError(
                f"observation must have shape [*B, {self.n_agents}, {self.obs_dim}] (n_agents, obs_dim), "
                f"got {list(observation.shape)}"
            )
        if not self.mlp._fast_path():
            x = counterfactual_inputs(observation, action, self.n_actions, agent_id=self.share_params)
            return self.mlp(x)  # [*B, n, A]
        return self._forward_factorised(observation, action)

    def _forward_factorised(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """The per-agent-parameter forward without materialising ``x`` (same values, see the module doc)."""
        *batch, n, obs_dim = observation.shape
        if tuple(action.shape) != (*batch, n):
            raise ValueError(
                f"action must have shape {[*batch, n]} (batch, n_agents) to match observation "
                f"{list(observation.shape)}, got {list(action.shape)}"
            )
        with bf16_gemms(self.mlp.compute_dtype, observation.device):
            if self.replicas > 1:
                return self._forward_replicas(observation, action)
            return self._forward_one(observation, action)

    def _forward_one(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """:meth:`_forward_factorised` for one replica (the parameters' n rows)."""
        *batch, n, obs_dim = observation.shape
        n_actions, joint = self.n_actions, n * obs_dim
        layers = self.mlp.agent_layers()  # in the compute dtype
        weight, bias = layers[0]  # W1 [n, H, n*o + n*A], b1 [n, H]
        dtype = weight.dtype
        joint_obs = observation.reshape(-1, joint).to(dtype)  # o = (o_1..o_n) flattened, [B, n*o]
        # W1_obs[i] o for all agents in one GEMM ([n*H, n*o] @ [n*o, B] inside matmul) -> [n, H, B]; matmul's
        # result is not an autograd view, so the in-place ops below need no CopySlices in the backward
        h = torch.matmul(weight[..., :joint], joint_obs.t())
        one_hot = F.one_hot(action.reshape(-1, n).long(), n_actions).to(dtype)  # [B, n(j), A]
        others = torch.ones(n, n, 1, 1, dtype=dtype, device=observation.device)
        others[torch.arange(n), torch.arange(n)] = 0.0  # others[i, j] = 1 if j != i
        # a_-i in feature-major layout: [n(i), n(j)*A, B], agent i's own slot zeroed
        others_actions = (one_hot.permute(1, 2, 0).unsqueeze(0) * others).reshape(n, n * n_actions, -1)
        # + W1_act[i] a_-i + b1[i]
        h = h.baddbmm_(weight[..., joint:], others_actions).add_(bias.unsqueeze(-1))
        out = agent_major_mlp(layers, h, start=1)  # [n, A, B]
        return out.permute(2, 0, 1).to(observation.dtype).contiguous().view(*batch, n, n_actions)

    def _forward_replicas(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """:meth:`_forward_factorised` for R replica-major blocks of the batch: replica r's critics (rows
        ``r*n .. r*n + n-1`` of the parameters) see only replica r's joint observations and actions."""
        *batch, n, obs_dim = observation.shape
        R, n_actions, joint = self.replicas, self.n_actions, n * obs_dim
        layers = self.mlp.agent_layers()
        weight, bias = layers[0]  # W1 [R*n, H, n*o + n*A], b1 [R*n, H]
        dtype, hidden = weight.dtype, weight.shape[1]
        joint_obs = split_replicas(observation.reshape(-1, joint).to(dtype), R)  # [R, M/R, n*o]
        # W1_obs[r, i] o_r for every replica and agent: one bmm [R, n*H, n*o] @ [R, n*o, M/R] -> [R*n, H, M/R]
        w_obs = weight[..., :joint].reshape(R, n * hidden, joint)
        obs_part = torch.bmm(w_obs, joint_obs.transpose(1, 2)).view(R * n, hidden, -1)
        # [R, M/R, n, A]
        one_hot = split_replicas(F.one_hot(action.reshape(-1, n).long(), n_actions).to(dtype), R)
        others = torch.ones(n, n, 1, 1, dtype=dtype, device=observation.device)
        others[torch.arange(n), torch.arange(n)] = 0.0  # others[i, j] = 1 if j != i
        # a_-i per replica, feature-major: [R, n(i), n(j)*A, M/R] -> [R*n, n*A, M/R]
        others_actions = (one_hot.permute(0, 2, 3, 1).unsqueeze(1) * others).reshape(R * n, n * n_actions, -1)
        # + W1_act a_-i out of place: obs_part is a view, and in-place ops on a view would cost a copy of the
        # whole hidden layer per op in the backward (autograd's CopySlices); h is a fresh tensor
        h = torch.bmm(weight[..., joint:], others_actions).add_(obs_part).add_(bias.unsqueeze(-1))
        out = agent_major_mlp(layers, h, start=1)  # [R*n, A, M/R]
        out = out.view(R, n, n_actions, -1).permute(0, 3, 1, 2)  # [R, M/R, n, A]
        return out.to(observation.dtype).contiguous().view(*batch, n, n_actions)


def make_critic(
    n_agents: int,
    obs_dim: int,
    n_actions: int = 5,
    *,
    spec: NetworkSpec | None = None,
    share_params: bool = False,
    num_cells: int = 128,
    depth: int = 2,
    device: torch.device | str = "cpu",
    group: str = "agents",
    compute_dtype: torch.dtype | None = None,
    replicas: int = 1,
) -> TensorDictModule:
    """The :class:`CounterfactualCritic` as the ``qvalue_network`` of :class:`~torchrl_damac.DAMACLoss`.

    ``spec`` (a :class:`~torchrl_damac.modules.NetworkSpec`) gives ``share_params``, ``num_cells``,
    ``depth``, ``device``, ``compute_dtype`` and ``replicas`` as one value, in place of those keywords (as
    :class:`CounterfactualCritic` documents them).

    Returns:
        A :class:`~tensordict.nn.TensorDictModule` reading ``(group, "observation")`` float
        ``[*B, n, o]`` and ``(group, "action")`` int64 ``[*B, n]``, writing ``(group, "action_value")``
        float ``[*B, n, A]`` where entry ``[b, i, u] = Q_i(o, (u, u_-i))``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> critic = make_critic(n_agents=3, obs_dim=18)
        >>> td = TensorDict({"agents": TensorDict({"observation": torch.randn(4, 3, 18),
        ...                                        "action": torch.randint(5, (4, 3))}, [4, 3])}, [4])
        >>> critic(td)["agents", "action_value"].shape
        torch.Size([4, 3, 5])
    """
    spec = NetworkSpec.resolve(spec, "make_critic", share_params=share_params, num_cells=num_cells,
                               depth=depth, device=device, compute_dtype=compute_dtype, replicas=replicas)
    critic = CounterfactualCritic(
        n_agents, obs_dim, n_actions, share_params=spec.share_params, num_cells=spec.num_cells,
        depth=spec.depth, device=spec.device, compute_dtype=spec.compute_dtype, replicas=spec.replicas,
    )
    return TensorDictModule(
        critic,
        in_keys=[(group, "observation"), (group, "action")],
        out_keys=[(group, "action_value")],
    )
