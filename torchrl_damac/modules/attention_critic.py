"""MAAC's attention critic (Iqbal and Sha, ICML 2019) with the counterfactual critic's contract.

For agent i, with e_j = f_j(o_j, u_j) the encoding of agent j's observation and action and
s_i = g_i(o_i) the encoding of agent i's observation alone::

    x_i = sum_{j != i} softmax_j(q_i . k_j / sqrt(d)) v_j,
    q_i = W_q s_i, k_j = W_k e_j, v_j = leaky(W_v e_j + b_v)

per attention head (the heads' ``x_i`` are concatenated), and::

    Q[b, i, u] = Q_i(o, (u, u_-i)) = h_i([s_i | x_i])[u].

Agent i's own action enters nowhere (only ``s_i`` and the *others'* encodings do), so one pass gives
the value of every own action, as :class:`~torchrl_damac.modules.CounterfactualCritic` does, and the
critic drops into :class:`~torchrl_damac.DAMACLoss` unchanged. The encoders ``f_j``, ``g_i`` and the
heads' input ``h_i`` have one parameter set per agent; ``W_q``, ``W_k``, ``W_v`` are shared by all
agents, as in MAAC. Everything is batched over agents (``bmm`` over an agent dimension) and over the
pairs (one logit tensor over every pair, the diagonal masked): there is no loop over agents.

Every layer computes in the *feature-major* layout ``[n, features, B]`` (agent, feature, sample; the
layout of :class:`~torchrl_damac.modules.BatchedMultiAgentMLP`), so the GEMMs read and write contiguous
blocks; with few agents the attention's per-(sample, head) dot products are elementwise products with
the batch innermost (see :func:`_attend_broadcast`), with many, small matrix products on projections
written sample-major. Where the layout changes, the products' gradients are written in their operands'
layouts (:class:`_BaddbmmKeepLayout`), so no elementwise op in the backward meets a transposed view.

MAAC details, each an option:

* ``input_norm=True``: MAAC's ``BatchNorm1d(affine=False)`` on every encoder input. MAAC keeps its
  critics in train mode whenever they run, so this is the batch standardisation
  ``(x - mean_B x) / sqrt(var_B x + 1e-5)`` and needs no running statistics.
* The attention logits ``[*B, n, heads, n]`` that enter the softmax, ``q_i . k_j / sqrt(d)``
  (``d = num_cells / heads``), are written next to the values (``("agents", "attention_logits")``).
  MAAC's regulariser squares the *unscaled* products ``q_i . k_j`` (it stores them before the
  ``1/sqrt(d)``): ``1e-3 * sum_heads mean_{batch, j != i} (q_i . k_j)^2`` for each agent i, summed over
  the agents. The critic's ``attention_logit_scale = 1/sqrt(d)`` says how to recover them
  (``logits / attention_logit_scale``); :class:`~torchrl_damac.DAMACLoss` (``attention_reg_coeff``) does.
"""
from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from tensordict.nn import TensorDictModule
from torch import nn

from .actor import _check_positive_int
from .batched_mlp import split_replicas
from .spec import NetworkSpec

__all__ = ["AttentionCritic", "make_attention_critic"]

_BN_EPS = 1e-5  # torch.nn.BatchNorm1d's default


def _feature_major(x: torch.Tensor, replicas: int) -> torch.Tensor:
    """``[*B, n, f]`` whose flattened batch is R replica-major blocks -> ``[R*n, f, M/R]``: row
    ``r*n + i`` holds replica r's agent i, features by samples (the layout every layer of the critic
    computes in)."""
    n, f = x.shape[-2:]
    blocks = split_replicas(x.reshape(-1, n, f), replicas)  # [R, M/R, n, f]
    return blocks.permute(0, 2, 3, 1).reshape(replicas * n, f, -1)


def _standardise(h: torch.Tensor) -> torch.Tensor:
    """BatchNorm1d(affine=False) in train mode on ``h`` ``[R*n, f, b]``:
    ``(h - mean_b h) / sqrt(var_b h + 1e-5)`` per replica, agent and feature, over that replica's
    samples."""
    centred = h - h.mean(-1, keepdim=True)
    # two passes instead of torch.var: its CPU kernel is a one-pass Welford reduction, which vectorises
    # worse than two plain means
    var = centred.square().mean(-1, keepdim=True)
    return centred * torch.rsqrt(var + _BN_EPS)


def _transposed(m: torch.Tensor) -> bool:
    """Whether the matrices of ``m`` ``[batch, rows, cols]`` are stored column by column (a transposed
    view)."""
    return m.shape[-1] > 1 and m.stride(-1) != 1 and m.stride(-2) == 1


class _BaddbmmKeepLayout(torch.autograd.Function):
    """``torch.baddbmm(bias, a, b)`` (``bias`` None: ``torch.bmm(a, b)``) whose gradients for ``a`` and
    ``b`` are laid out like ``a`` and ``b``.

    Autograd's ``bmm`` backward always writes ``grad_a = g @ b^T`` and ``grad_b = a^T @ g`` row by row.
    Where an operand is a transposed view (the layout change between the feature-major layers and the
    sample-major attention), its gradient then comes back as a transposed view, and every elementwise
    op after it (``leaky_relu``'s backward, the head split's copy) runs over strided memory, where
    torch's CPU kernels do not vectorise. Here such a gradient is computed as the transposed product
    instead (``(b g^T)^T``), which the GEMM writes in the operand's own layout at no extra cost."""

    @staticmethod
    def forward(ctx, bias, a, b):
        ctx.save_for_backward(a, b)
        ctx.bias_shape = None if bias is None else bias.shape
        return torch.bmm(a, b) if bias is None else torch.baddbmm(bias, a, b)

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad):
        a, b = ctx.saved_tensors
        grad_bias = grad_a = grad_b = None
        if ctx.bias_shape is not None and ctx.needs_input_grad[0]:
            grad_bias = grad.sum_to_size(ctx.bias_shape)
        if ctx.needs_input_grad[1]:  # g @ b^T
            grad_a = (torch.bmm(b, grad.transpose(1, 2)).transpose(1, 2) if _transposed(a)
                      else torch.bmm(grad, b.transpose(1, 2)))
        if ctx.needs_input_grad[2]:  # a^T @ g
            grad_b = (torch.bmm(grad.transpose(1, 2), a).transpose(1, 2) if _transposed(b)
                      else torch.bmm(a.transpose(1, 2), grad))
        return grad_bias, grad_a, grad_b


def _baddbmm(bias: torch.Tensor | None, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """``bias + a @ b`` (``[batch, m, k] @ [batch, k, p]``, ``bias`` broadcast to ``[batch, m, p]`` or None),
    with gradients in the operands' layouts (:class:`_BaddbmmKeepLayout`)."""
    return _BaddbmmKeepLayout.apply(bias, a, b)


def _shared_linear(layer: nn.Module, h: torch.Tensor, replicas: int, n_agents: int,
                   sample_major: bool = False) -> torch.Tensor:
    """A layer shared by the agents (``nn.Linear`` or :class:`_ReplicaLinear`) on ``h`` ``[R*n, in, b]``: one
    ``bmm`` whose batch broadcasts each replica's weight over its n agents. Returns ``[R*n, out, b]``, or
    with ``sample_major`` the same numbers as a contiguous ``[R*n, b, out]`` (the transposed product)."""
    R, n = replicas, n_agents
    out_features, in_features = layer.weight.shape[0] // R, layer.weight.shape[1]
    weight = layer.weight.view(R, 1, out_features, in_features).expand(R, n, out_features, in_features)
    weight = weight.reshape(R * n, out_features, in_features)  # a view when R = 1
    if sample_major:
        left, right = h.transpose(1, 2), weight.transpose(1, 2)  # [R*n, b, in] @ [R*n, in, out]
        bias_shape = (R, 1, 1, out_features)
    else:
        left, right = weight, h  # [R*n, out, in] @ [R*n, in, b]
        bias_shape = (R, 1, out_features, 1)
    if layer.bias is None:
        return _baddbmm(None, left, right)
    bias = layer.bias.view(bias_shape).expand(R, n, *bias_shape[2:]).reshape(R * n, *bias_shape[2:])
    return _baddbmm(bias, left, right)


#: largest ``[R, n, n, heads, d, b]`` product (elements) the attention forms by broadcasting; beyond it,
#: batched matrix products. The broadcast products' memory grows as n^2 while a ``bmm``'s fixed cost per
#: call does not, so the threshold sits where broadcasting stops paying off for MAAC's whole update at
#: b = 1024, 128 features, 4 heads: 3 agents (4.7 MB float32 products). ``python -m
#: benchmarks.ad_hoc.attention_paths`` measures both paths (benchmarks/RESULTS.md, section "MAAC against
#: its reference").
_BROADCAST_MAX_ELEMENTS = 3 * 3 * 128 * 1024


def _attends_by_broadcast(replicas: int, n_agents: int, width: int, batch: int) -> bool:
    """Whether the attention of R replicas of n agents, ``width = heads * d`` features and ``batch`` samples
    per replica uses :func:`_attend_broadcast` (else :func:`_attend_bmm`)."""
    return replicas * n_agents * n_agents * width * batch <= _BROADCAST_MAX_ELEMENTS


def _attend_broadcast(queries: torch.Tensor, keys: torch.Tensor,
                      values: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Attention over the other agents as broadcast elementwise products (few agents).

    Args:
        queries, keys, values: ``[R, n, heads, d, b]`` (feature-major: replica, agent, head, feature, sample).

    Returns:
        ``attended`` ``[R, n, heads, d, b]``, ``sum_{j != i} softmax_j(logits[:, i, j]) values[:, j]``, and
        ``logits`` ``[R, n(i), n(j), heads, b]``, ``q_i . k_j / sqrt(d)`` (the diagonal included).

    With the batch innermost the dot products over ``d`` and the sums over ``j`` vectorise, where a
    ``[n, d] x [d, n]`` matrix product per sample and head is mostly the cost of a BLAS call; the
    products' memory grows as n^2 (see ``_BROADCAST_MAX_ELEMENTS``).
    """
    n, d = queries.shape[1], queries.shape[3]
    logits = (queries.unsqueeze(2) * keys.unsqueeze(1)).sum(4).mul_(1.0 / math.sqrt(d))  # [R, i, j, heads, b]
    mask = torch.eye(n, dtype=torch.bool, device=logits.device).view(n, n, 1, 1)
    weights = torch.softmax(logits.masked_fill(mask, float("-inf")), 2)  # over j != i
    return (weights.unsqueeze(4) * values.unsqueeze(1)).sum(2), logits


class _ContiguousGradient(torch.autograd.Function):
    """The identity, whose backward hands on the incoming gradient made contiguous.

    The logits go out in the contract's sample-major layout ``[*B, n, heads, n]``, a permuted view of the
    attention's ``[R, i, j, heads, b]``; the regulariser's gradient comes back through that permutation
    with the batch's stride ``n * heads * n``, and the backward of the broadcast products on it no longer
    vectorises. One small copy here keeps them contiguous."""

    @staticmethod
    def forward(ctx, x: torch.Tensor) -> torch.Tensor:
        return x.view_as(x)

    @staticmethod
    def backward(ctx, grad: torch.Tensor) -> torch.Tensor:
        return grad.contiguous()


def _softmax_rows(x: torch.Tensor) -> torch.Tensor:
    """``torch.softmax(x, -1)`` for many short rows (``[R*b*heads, n, n]``), as elementwise ops: torch's CPU
    softmax vectorises along the row, and a row of a few agents is too short to fill a vector; these
    elementwise ops vectorise over the whole tensor."""
    e = (x - x.amax(-1, keepdim=True).detach()).exp()
    return e / e.sum(-1, keepdim=True)


def _attend_bmm(queries: torch.Tensor, keys: torch.Tensor, values: torch.Tensor,
                heads: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Attention over the other agents as one small matrix product per replica, sample and head (many agents).

    Args:
        queries, keys, values: ``[R, n, b, heads * d]`` (sample-major: replica, agent, sample, feature).
        heads: attention heads.

    Returns:
        ``attended`` ``[R, n, b, heads * d]`` and ``logits`` ``[R, b, heads, n(i), n(j)]`` (as
        :func:`_attend_broadcast`'s, in another layout).
    """
    R, n, b, width = queries.shape
    d = width // heads

    def per_head(x):  # [R, n, b, heads * d] -> [R*b*heads, n, d], one copy with d contiguous
        return x.view(R, n, b, heads, d).permute(0, 2, 3, 1, 4).reshape(-1, n, d)

    q, k, v = per_head(queries), per_head(keys), per_head(values)
    logits = torch.bmm(q, k.transpose(1, 2)).mul_(1.0 / math.sqrt(d))  # [R*b*heads, i, j]
    mask = torch.eye(n, dtype=torch.bool, device=logits.device)
    attended = torch.bmm(_softmax_rows(logits.masked_fill(mask, float("-inf"))), v)  # [R*b*heads, n, d]
    attended = attended.view(R, b, heads, n, d).permute(0, 3, 1, 2, 4).reshape(R, n, b, width)
    return attended, logits.view(R, b, heads, n, n)


class _AgentLinear(nn.Module):
    """``n`` independent linear layers applied at once (one ``baddbmm``), in the feature-major layout.

    ``weight`` ``[R*n, in, out]`` and ``bias`` ``[R*n, out]``: replica r's agent i in row ``r*n + i``
    (``R = replicas``), each row initialised as ``nn.Linear`` would be."""

    def __init__(self, n_agents: int, in_features: int, out_features: int, device=None, replicas: int = 1):
        super().__init__()
        self.weight = nn.Parameter(torch.empty(replicas * n_agents, in_features, out_features, device=device))
        self.bias = nn.Parameter(torch.empty(replicas * n_agents, out_features, device=device))
        bound = 1.0 / math.sqrt(in_features)  # nn.Linear's default initialisation, per agent
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, h: torch.Tensor, h2: torch.Tensor | None = None) -> torch.Tensor:
        """``h`` ``[R*n, in, b]`` -> ``[R*n, out, b]`` (row ``r*n + i`` through replica r's agent i's layer).

        With ``h2`` ``[R*n, in2, b]`` the layer's input is ``[h | h2]`` (``in + in2`` features) without
        concatenating it: the weight's first ``in`` rows act on ``h``, the rest on ``h2``."""
        weight = self.weight.transpose(1, 2)  # [R*n, out, in]
        if h2 is None:
            return _baddbmm(self.bias.unsqueeze(-1), weight, h)
        split = h.shape[1]
        out = _baddbmm(self.bias.unsqueeze(-1), weight[:, :, :split], h)
        return _baddbmm(out, weight[:, :, split:], h2)


class _ReplicaLinear(nn.Module):
    """R independent ``nn.Linear(in, out)`` side by side, for the layers MAAC shares between agents.

    ``weight`` is ``[R*out, in]`` (replica r's ``nn.Linear.weight`` in rows ``[r*out, (r+1)*out)``, so the
    first dimension is replica-major like every replicated parameter) and ``bias`` ``[R*out]``: parameters
    only, applied by :func:`_shared_linear` as an ``nn.Linear`` of the unreplicated critic is."""

    def __init__(self, in_features: int, out_features: int, bias: bool, device, replicas: int):
        super().__init__()
        layers = [nn.Linear(in_features, out_features, bias=bias, device=device) for _ in range(replicas)]
        self.weight = nn.Parameter(torch.cat([layer.weight.detach() for layer in layers]))
        self.bias = nn.Parameter(torch.cat([layer.bias.detach() for layer in layers])) if bias else None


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
        replicas: independent copies side by side: every parameter gets R
            replica-major rows (the shared ``W_q, W_k, W_v`` one set per replica) and the flattened batch
            is R replica-major blocks, each seen only by its replica (BatchNorm statistics included).

    Shapes:
        ``forward(observation [*B, n, o] float, action [*B, n] int64)`` returns ``(values [*B, n, A],
        logits [*B, n, heads, n])``; ``values[b, i, u] = Q_i(o_b, (u, u_-i,b))`` does not depend on
        ``action[..., i]``; ``logits[b, i, h, j]`` is head h's attention logit of agent i on agent j as the
        softmax reads it, ``q_i . k_j * attention_logit_scale`` (``0`` for ``j = i``, which is masked out of
        the softmax).

    Attributes:
        head_dim: ``d = num_cells / heads``, the size of one head's queries and keys.
        attention_logit_scale: ``1 / sqrt(d)``, the factor between the raw products ``q_i . k_j`` (what
            MAAC's regulariser squares) and the returned ``logits``.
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
            raise ValueError("n_agents must be >= 2 for an attention critic (agents attend to the others), "
                             f"got {n_agents}")
        self.obs_dim = _check_positive_int("obs_dim", obs_dim)
        self.n_actions = _check_positive_int("n_actions", n_actions)
        hidden = _check_positive_int("num_cells", num_cells)
        self.heads = _check_positive_int("heads", heads)
        if hidden % heads:
            raise ValueError(f"num_cells={hidden} must be divisible by heads={heads}")
        self.head_dim = hidden // heads
        self.attention_logit_scale = 1.0 / math.sqrt(self.head_dim)  # logits = scale * q.k (see Attributes)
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

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        n, A, R = self.n_agents, self.n_actions, self.replicas
        if observation.shape[-2:] != (n, self.obs_dim):
            raise ValueError(f"observation must have shape [*B, {n}, {self.obs_dim}] (n_agents, obs_dim), "
                             f"got {list(observation.shape)}")
        if tuple(action.shape) != tuple(observation.shape[:-1]):
            raise ValueError(f"action must have shape {list(observation.shape[:-1])} (batch, n_agents), "
                             f"got {list(action.shape)}")
        *batch, _, _ = observation.shape
        state_action = torch.cat((observation, F.one_hot(action.long(), A).to(observation.dtype)), -1)
        state_action, state = _feature_major(state_action, R), _feature_major(observation, R)  # [R*n, f, b]
        if self.input_norm:
            state_action, state = _standardise(state_action), _standardise(state)
        encoded = F.leaky_relu_(self.state_action_encoder(state_action))  # e_j, [R*n, H, b]
        own = F.leaky_relu_(self.state_encoder(state))  # s_i, [R*n, H, b]
        heads, d, b = self.heads, self.head_dim, own.shape[-1]
        broadcast = _attends_by_broadcast(R, n, heads * d, b)
        # [R*n, H, b], or for the small bmm's written sample-major ([R*n, b, H], the GEMM's transpose)
        queries, keys, values = (_shared_linear(layer, x, R, n, sample_major=not broadcast)
                                 for layer, x in ((self.query, own), (self.key, encoded),
                                                  (self.value, encoded)))
        values = F.leaky_relu_(values)
        if broadcast:
            shape = (R, n, heads, d, b)
            attended, logits = _attend_broadcast(queries.view(shape), keys.view(shape), values.view(shape))
            attended = attended.view(R * n, -1, b)  # x_i, heads concatenated, [R*n, H, b]
            logits = _ContiguousGradient.apply(logits).permute(0, 4, 1, 3, 2)  # -> [R, b, i, heads, j]
        else:
            shape = (R, n, b, heads * d)
            attended, logits = _attend_bmm(queries.view(shape), keys.view(shape), values.view(shape), heads)
            attended = attended.view(R * n, b, -1).transpose(1, 2)  # x_i as a [R*n, H, b] view
            logits = logits.transpose(2, 3)  # [R, b, heads, i, j] -> [R, b, i, heads, j]
        hidden = F.leaky_relu_(self.head_hidden(own, attended))
        q_values = self.head_out(hidden)  # [R*n, A, b]
        q_values = q_values.view(R, n, A, -1).permute(0, 3, 1, 2).reshape(*batch, n, A)
        self_mask = torch.eye(n, dtype=torch.bool, device=logits.device).view(n, 1, n)
        logits = logits.masked_fill(self_mask, 0.0).reshape(*batch, n, heads, n)
        return q_values, logits


def make_attention_critic(
    n_agents: int,
    obs_dim: int,
    n_actions: int = 5,
    *,
    spec: NetworkSpec | None = None,
    num_cells: int = 128,
    heads: int = 4,
    input_norm: bool = False,
    device: torch.device | str = "cpu",
    group: str = "agents",
    replicas: int = 1,
) -> TensorDictModule:
    """:class:`AttentionCritic` as a ``qvalue_network`` for :class:`~torchrl_damac.DAMACLoss` (MAAC);
    ``replicas`` as there. ``spec`` (a :class:`~torchrl_damac.modules.NetworkSpec`): ``num_cells``,
    ``device`` and ``replicas`` as one value, in place of those keywords (the attention critic has its own
    layers, one encoder per agent, and computes in float32: the spec's ``depth``, ``share_params`` and
    ``compute_dtype`` are the other networks').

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
    spec = NetworkSpec.resolve(spec, "make_attention_critic", num_cells=num_cells, device=device,
                               replicas=replicas)
    critic = AttentionCritic(n_agents, obs_dim, n_actions, num_cells=spec.num_cells, heads=heads,
                             input_norm=input_norm, device=spec.device, replicas=spec.replicas)
    return TensorDictModule(
        critic,
        in_keys=[(group, "observation"), (group, "action")],
        out_keys=[(group, "action_value"), (group, "attention_logits")],
    )
