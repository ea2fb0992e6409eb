"""MAAC's attention critic (Iqbal and Sha, ICML 2019) with the counterfactual critic's contract.

For agent i, with e_j = f_j(o_j, u_j) the encoding of agent j's observation and action and
s_i = g_i(o_i) the encoding of agent i's observation alone:

    x_i = sum_{j != i} softmax_j(q_i . k_j / sqrt(d)) v_j,   q_i = W_q s_i, k_j = W_k e_j, v_j = leaky(W_v e_j + b_v)

per attention head (the heads' ``x_i`` are concatenated), and

    Q[b, i, u] = Q_i(o, (u, u_-i)) = h_i([s_i | x_i])[u].

Agent i's own action enters nowhere (only ``s_i`` and the *others'* encodings do), so one pass gives
the value of every own action, as :class:`~torchrl_damac.modules.CounterfactualCritic` does, and the
critic drops into :class:`~torchrl_damac.DAMACLoss` unchanged. The encoders ``f_j``, ``g_i`` and the
heads' input ``h_i`` have one parameter set per agent; ``W_q``, ``W_k``, ``W_v`` are shared by all
agents, as in MAAC. Everything is batched over agents (``bmm`` over an agent dimension) and over the
pairs (one ``[B, heads, n, n]`` logit tensor with the diagonal masked): there is no loop over agents.

MAAC details, each an option:

* ``input_norm=True``: MAAC's ``BatchNorm1d(affine=False)`` on every encoder input. MAAC keeps its
  critics in train mode whenever they run, so this is the batch standardisation
  ``(x - mean_B x) / sqrt(var_B x + 1e-5)`` and needs no running statistics.
* The attention logits ``[*B, n, heads, n]`` are written next to the values
  (``("agents", "attention_logits")``), for MAAC's regulariser ``1e-3 * mean(logit^2)``.
"""
from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from tensordict.nn import TensorDictModule
from torch import nn

from .actor import _check_positive_int
from .batched_mlp import split_replicas

__all__ = ["AttentionCritic", "make_attention_critic"]

_BN_EPS = 1e-5  # torch.nn.BatchNorm1d's default


def _standardise(x: torch.Tensor, replicas: int = 1) -> torch.Tensor:
    """Batch standardisation over every dimension but the last two (``[*B, n, f]``): BatchNorm1d(affine=False)
    in train mode, per agent and feature (and per replica: the statistics of each replica-major block)."""
    if replicas > 1:
        blocks = split_replicas(x.reshape(-1, *x.shape[-2:]), replicas)  # [R, M/R, n, f]
        mean = blocks.mean(1, keepdim=True)
        var = blocks.var(1, keepdim=True, correction=0)
        return ((blocks - mean) / torch.sqrt(var + _BN_EPS)).reshape(x.shape)
    dims = tuple(range(x.ndim - 2))
    mean = x.mean(dims, keepdim=True)
    var = x.var(dims, keepdim=True, correction=0)
    return (x - mean) / torch.sqrt(var + _BN_EPS)


class _AgentLinear(nn.Module):
    """``n`` independent linear layers applied at once: ``[*B, n, in] -> [*B, n, out]`` (one ``bmm``).

    With ``replicas=R`` the parameters have ``R*n`` rows (replica r's agent i in row ``r*n + i``) and the
    flattened batch is R replica-major blocks, block r going through replica r's rows only."""

    def __init__(self, n_agents: int, in_features: int, out_features: int, device=None, replicas: int = 1):
        super().__init__()
        self.replicas = replicas
        self.weight = nn.Parameter(torch.empty(replicas * n_agents, in_features, out_features, device=device))
        self.bias = nn.Parameter(torch.empty(replicas * n_agents, out_features, device=device))
        bound = 1.0 / math.sqrt(in_features)  # nn.Linear's default initialisation, per agent
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        *batch, n, f = x.shape
        if self.replicas > 1:
            R = self.replicas
            blocks = split_replicas(x.reshape(-1, n, f), R)  # [R, M/R, n, in]
            flat = blocks.transpose(1, 2).reshape(R * n, -1, f)  # [R*n, M/R, in]
            out = torch.baddbmm(self.bias.unsqueeze(1), flat, self.weight)  # [R*n, M/R, out]
            return out.view(R, n, -1, out.shape[-1]).transpose(1, 2).reshape(*batch, n, -1)
        flat = x.reshape(-1, n, f).transpose(0, 1)  # [n, B, in]
        out = torch.baddbmm(self.bias.unsqueeze(1), flat, self.weight)  # [n, B, out]
        return out.transpose(0, 1).reshape(*batch, n, -1)


class _ReplicaLinear(nn.Module):
    """R independent ``nn.Linear(in, out)`` side by side, for the layers MAAC shares between agents.

    ``weight`` is ``[R*out, in]`` (replica r's ``nn.Linear.weight`` in rows ``[r*out, (r+1)*out)``, so the
    first dimension is replica-major like every replicated parameter) and ``bias`` ``[R*out]``; the input's
    flattened batch is R replica-major blocks: ``[*B, n, in] -> [*B, n, out]``."""

    def __init__(self, in_features: int, out_features: int, bias: bool, device, replicas: int):
        super().__init__()
        self.replicas, self.out_features = replicas, out_features
        layers = [nn.Linear(in_features, out_features, bias=bias, device=device) for _ in range(replicas)]
        self.weight = nn.Parameter(torch.cat([layer.weight.detach() for layer in layers]))
        self.bias = nn.Parameter(torch.cat([layer.bias.detach() for layer in layers])) if bias else None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        *batch, n, f = x.shape
        R, out = self.replicas, self.out_features
        blocks = split_replicas(x.reshape(-1, f), R)  # [R, M/R*n, in]: a block's rows stay in its replica
        weight = self.weight.view(R, out, f).transpose(1, 2)  # [R, in, out]
        if self.bias is None:
            y = torch.bmm(blocks, weight)
        else:
            y = torch.baddbmm(self.bias.view(R, 1, out), blocks, weight)
        return y.reshape(*batch, n, out)


class AttentionCritic(nn.Module):
    """``Q_i(o, (., u_-i))`` for every agent through attention over the other agents (MAAC).

    Args:
        n_agents: number of agents ``n`` (at least 2: agent i attends to the others).
        obs_dim: size ``o`` of one agent's observation.
        n_actions: number of discrete actions ``A``.
        num_cells: width of the encodings and of the output head's hidden layer (128 in MAAC).
        heads: attention heads; ``num_cells`` must be divisible by it (4 in MAAC).
        input_norm: MAAC's input BatchNorm (see the module docstring).
        device: device of the parameters.
        replicas: independent copies side by side (``train.num_seeds``): every parameter gets R
            replica-major rows (the shared ``W_q, W_k, W_v`` one set per replica) and the flattened batch
            is R replica-major blocks, each seen only by its replica (BatchNorm statistics included).

    Shapes:
        ``forward(observation [*B, n, o] float, action [*B, n] int64)`` returns ``(values [*B, n, A],
        logits [*B, n, heads, n])``; ``values[b, i, u] = Q_i(o_b, (u, u_-i,b))`` does not depend on
        ``action[..., i]``; ``logits[b, i, h, j]`` is head h's attention logit of agent i on agent j
        (``0`` for ``j = i``, which is masked out of the softmax).
    """

    def __init__(
        self,
        n_agents: int,
        obs_dim: int,
        n_actions: int = 5,
        *,
        num_cells: int = 128,
        heads: int = 4,
        input_norm: bool = False,
        device: torch.device | str = "cpu",
        replicas: int = 1,
    ):
        super().__init__()
        self.replicas = _check_positive_int("replicas", replicas)
        self.n_agents = _check_positive_int("n_agents", n_agents)
        if n_agents < 2:
            raise ValueError(f"n_agents must be >= 2 for an attention critic (agents attend to the others), got {n_agents}")
        self.obs_dim = _check_positive_int("obs_dim", obs_dim)
        self.n_actions = _check_positive_int("n_actions", n_actions)
        hidden = _check_positive_int("num_cells", num_cells)
        self.heads = _check_positive_int("heads", heads)
        if hidden % heads:
            raise ValueError(f"num_cells={hidden} must be divisible by heads={heads}")
        self.head_dim = hidden // heads
        self.input_norm = bool(input_norm)
        n, dev, R = n_agents, torch.device(device), self.replicas
        self.state_action_encoder = _AgentLinear(n, obs_dim + n_actions, hidden, dev, R)  # f_j(o_j, u_j)
        self.state_encoder = _AgentLinear(n, obs_dim, hidden, dev, R)  # g_i(o_i)
        if R == 1:
            shared = lambda bias: nn.Linear(hidden, hidden, bias=bias, device=dev)  # noqa: E731
        else:
            shared = lambda bias: _ReplicaLinear(hidden, hidden, bias, dev, R)  # noqa: E731
        self.query = shared(False)  # W_q, all heads side by side
        self.key = shared(False)  # W_k
        self.value = shared(True)  # W_v, b_v
        self.head_hidden = _AgentLinear(n, 2 * hidden, hidden, dev, R)  # h_i, first layer
        self.head_out = _AgentLinear(n, hidden, n_actions, dev, R)  # h_i, output

    def _split_heads(self, x: torch.Tensor) -> torch.Tensor:
        """``[*B, n, heads * d] -> [*B, heads, n, d]``."""
        *batch, n, _ = x.shape
        return x.reshape(*batch, n, self.heads, self.head_dim).transpose(-3, -2)

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        n, A = self.n_agents, self.n_actions
        if observation.shape[-2:] != (n, self.obs_dim):
            raise ValueError(f"observation must have shape [*B, {n}, {self.obs_dim}] (n_agents, obs_dim), "
                             f"got {list(observation.shape)}")
        if tuple(action.shape) != tuple(observation.shape[:-1]):
            raise ValueError(f"action must have shape {list(observation.shape[:-1])} (batch, n_agents), "
                             f"got {list(action.shape)}")
        state_action = torch.cat((observation, F.one_hot(action.long(), A).to(observation.dtype)), -1)
        state = observation
        if self.input_norm:
            state_action, state = _standardise(state_action, self.replicas), _standardise(state, self.replicas)
        encoded = F.leaky_relu(self.state_action_encoder(state_action))  # e_j, [*B, n, H]
        own = F.leaky_relu(self.state_encoder(state))  # s_i, [*B, n, H]
        queries = self._split_heads(self.query(own))  # [*B, heads, n, d]
        keys = self._split_heads(self.key(encoded))  # [*B, heads, n, d]
        values = self._split_heads(F.leaky_relu(self.value(encoded)))  # [*B, heads, n, d]
        logits = queries @ keys.transpose(-1, -2) / math.sqrt(self.head_dim)  # [*B, heads, n(i), n(j)]
        self_mask = torch.eye(n, dtype=torch.bool, device=logits.device)  # not a buffer: losses optimise all tensors
        weights = torch.softmax(logits.masked_fill(self_mask, float("-inf")), -1)  # j != i only
        attended = (weights @ values).transpose(-3, -2).reshape(*own.shape)  # x_i, heads concatenated, [*B, n, H]
        hidden = F.leaky_relu(self.head_hidden(torch.cat((own, attended), -1)))
        return self.head_out(hidden), logits.masked_fill(self_mask, 0.0).transpose(-3, -2)  # [*B, n, heads, n]


def make_attention_critic(
    n_agents: int,
    obs_dim: int,
    n_actions: int = 5,
    *,
    num_cells: int = 128,
    heads: int = 4,
    input_norm: bool = False,
    device: torch.device | str = "cpu",
    group: str = "agents",
    replicas: int = 1,
) -> TensorDictModule:
    """:class:`AttentionCritic` as a ``qvalue_network`` for :class:`~torchrl_damac.DAMACLoss` (MAAC);
    ``replicas`` as there.

    Returns:
        A :class:`~tensordict.nn.TensorDictModule` reading ``(group, "observation")`` ``[*B, n, o]``
        and ``(group, "action")`` int64 ``[*B, n]``, writing ``(group, "action_value")`` ``[*B, n, A]``
        (entry ``[b, i, u] = Q_i(o, (u, u_-i))``, the contract of :func:`make_critic`) and
        ``(group, "attention_logits")`` ``[*B, n, heads, n]`` (agent i's logits on every agent j).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> critic = make_attention_critic(n_agents=3, obs_dim=18)
        >>> td = TensorDict({"agents": TensorDict({"observation": torch.randn(4, 3, 18),
        ...                                        "action": torch.randint(5, (4, 3))}, [4, 3])}, [4])
        >>> critic(td)["agents", "action_value"].shape
        torch.Size([4, 3, 5])
    """
    critic = AttentionCritic(n_agents, obs_dim, n_actions, num_cells=num_cells, heads=heads,
                             input_norm=input_norm, device=device, replicas=replicas)
    return TensorDictModule(
        critic,
        in_keys=[(group, "observation"), (group, "action")],
        out_keys=[(group, "action_value"), (group, "attention_logits")],
    )
