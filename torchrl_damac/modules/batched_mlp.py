"""A :class:`~torchrl.modules.MultiAgentMLP` whose per-agent forward is one batched GEMM per layer.

With ``share_params=False`` TorchRL's ``MultiAgentMLP`` runs ``torch.vmap`` over a functional call of
one agent's MLP. Under vmap every ``Linear`` becomes a batched matmul followed by a separate bias
add, and the activations run on strided views. :class:`BatchedMultiAgentMLP` keeps the very same
parameters (``params``, a ``TensorDictParams`` with batch ``[n_agents]``, initialised by TorchRL) and
computes the same function in the *agent-major, feature-major* layout ``h[i, :, b]``:

    h_{l+1}[i] = act(W_l[i] @ h_l[i] + b_l[i])        (one ``torch.bmm`` per layer)

which is what the DAMAC update spends its time in (see ``benchmarks/update_throughput.py``).

``compute_dtype=torch.bfloat16`` runs that forward (and so its backward) in bfloat16: the parameters
stay float32 (the optimiser's master weights) and are cast at each call, the input is cast on the way
in and the output back to the input's dtype on the way out. On CPUs with AMX the GEMMs are several
times faster and the activations half the bytes; the values are bfloat16's (8 bits of mantissa). On
CPUs without bfloat16 GEMMs the GEMMs go through float32 with the same numbers
(:mod:`torchrl_damac.modules.bf16_gemm`).
Shared or centralised networks, and MLPs with layers other than ``Linear`` and elementwise
activations, use the parent's forward unchanged.

``replicas=R`` holds R independent copies of the n agents' networks (seeds side by side in one
process, :mod:`torchrl_damac.replica_layout`): the parameters have R*n rows, replica r's agent i in row
``r*n + i``, and the leading batch is *replica-major*: of the ``M`` flattened batch rows, rows
``[r*M/R, (r+1)*M/R)`` belong to replica r. One ``bmm`` per layer still computes every replica's every
agent; replicas share nothing.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn
from torchrl.modules import MultiAgentMLP

from ..replica_layout import split_replicas
from .bf16_gemm import bf16_gemms

__all__ = ["BatchedMultiAgentMLP", "agent_major_mlp", "split_replicas"]

# activations that act elementwise, so they can run in any layout
_ELEMENTWISE = (nn.LeakyReLU, nn.ReLU, nn.Tanh, nn.ELU, nn.GELU, nn.SiLU, nn.Sigmoid, nn.Identity)


def _activate(layer: nn.Module, h: torch.Tensor) -> torch.Tensor:
    """Apply an elementwise activation, in place where autograd allows it (it saves the result)."""
    if isinstance(layer, nn.LeakyReLU) and layer.negative_slope > 0:
        return F.leaky_relu_(h, layer.negative_slope)
    if isinstance(layer, nn.ReLU):
        return F.relu_(h)
    return layer(h)


def agent_major_mlp(layers, h: torch.Tensor, start: int = 0) -> torch.Tensor:
    """Run per-agent layers on ``h`` ``[n, in, B]``; returns ``[n, out, B]``.

    Each ``Linear`` is ``W_l[i] @ h[i] + b_l[i]`` (one ``bmm``, bias added in place); leaky ReLU and
    ReLU run in place on that fresh output (their backward needs only the result), which halves the
    memory traffic of the elementwise work at these sizes.

    Args:
        layers: ``[(W [n, out, in], b [n, out]) | activation module, ...]`` as returned by
            :meth:`BatchedMultiAgentMLP.agent_layers`.
        h: agent-major, feature-major input ``[n, in, B]`` (row i is agent i's batch of inputs).
        start: index of the first entry of ``layers`` to apply.
    """
    for layer in layers[start:]:
        if isinstance(layer, tuple):
            weight, bias = layer
            h = torch.bmm(weight, h).add_(bias.unsqueeze(-1))  # W_l[i] @ h[i] + b_l[i], [n, out, B]
        else:
            h = _activate(layer, h)
    return h


class BatchedMultiAgentMLP(MultiAgentMLP):
    """``MultiAgentMLP`` (same arguments, parameters and outputs) with a vmap-free per-agent forward.

    Input ``[*B, n, in]``, output ``[*B, n, out]``, as the parent.

    Keyword Args:
        compute_dtype: ``None`` (default: the parameters' dtype) or ``torch.bfloat16``, the dtype the
            fast path computes in (see the module docstring); the parent's path ignores it.
        replicas: independent copies of the agents' networks (default 1); with ``R > 1`` the input's
            flattened batch must split into R replica-major blocks (see the module docstring), and the
            networks must be per-agent (``share_params=False``, ``centralized=False``).
    """

    def __init__(self, *args, compute_dtype: torch.dtype | None = None, replicas: int = 1, **kwargs):
        if compute_dtype not in (None, torch.float32, torch.bfloat16):
            raise ValueError("compute_dtype must be None, torch.float32 or torch.bfloat16, "
                             f"got {compute_dtype!r}")
        if not isinstance(replicas, int) or isinstance(replicas, bool) or replicas < 1:
            raise ValueError(f"replicas must be an integer >= 1, got {replicas!r}")
        if replicas > 1:
            if kwargs.get("share_params") or kwargs.get("centralized"):
                raise ValueError("replicas > 1 needs per-agent networks "
                                 "(share_params=False, centralized=False)")
            n_agents = kwargs.pop("n_agents")
            kwargs["n_agents"] = replicas * n_agents  # R*n parameter rows, each initialised independently
        super().__init__(*args, **kwargs)
        self.compute_dtype = compute_dtype
        self.replicas = replicas
        self.agents_per_replica = self.n_agents // replicas

    def _fast_path(self) -> bool:
        if self.share_params or self.centralized or not self.initialized:
            return False
        return all(isinstance(m, (nn.Linear, *_ELEMENTWISE)) for m in self._empty_net)

    def agent_layers(self) -> list:
        """The network as ``[(W [n, out, in], b [n, out]) | activation, ...]`` with the *current* params.

        Read at call time, so parameters swapped in with ``TensorDict.to_module`` (a loss's
        functional and target parameters) are the ones used.
        """
        layers = []
        dtype = self.compute_dtype
        for index, module in enumerate(self._empty_net):
            if isinstance(module, nn.Linear):
                p = self.params.get(str(index))
                weight, bias = p.get("weight"), p.get("bias")
                if dtype is not None:  # a cast per call: gradients reach the float32 parameters through it
                    weight, bias = weight.to(dtype), bias.to(dtype)
                layers.append((weight, bias))
            else:
                layers.append(module)
        return layers

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        if not self._fast_path():
            return super().forward(*inputs)
        x = torch.cat(inputs, -1) if len(inputs) > 1 else inputs[0]
        if x.ndim < 2 or x.shape[-2] != self.agents_per_replica:
            raise ValueError(
                f"Multi-agent network expected input with shape[-2]={self.agents_per_replica}, "
                f"got {list(x.shape)}"
            )
        *batch, n, n_in = x.shape
        if self.replicas > 1:
            return self._forward_replicas(x)
        h = x.reshape(-1, n, n_in).permute(1, 2, 0)  # [n, in, B]
        if self.compute_dtype is not None:
            h = h.to(self.compute_dtype)
        with bf16_gemms(self.compute_dtype, x.device):
            out = agent_major_mlp(self.agent_layers(), h)  # [n, out, B]
        return out.permute(2, 0, 1).to(x.dtype).contiguous().view(*batch, n, out.shape[1])

    def _forward_replicas(self, x: torch.Tensor) -> torch.Tensor:
        """``x`` ``[*B, n, in]`` whose flattened batch is R replica-major blocks -> ``[*B, n, out]``."""
        *batch, n, n_in = x.shape
        R = self.replicas
        h = split_replicas(x.reshape(-1, n, n_in), R)  # [R, M/R, n, in]
        # [R*n, in, M/R]: row r*n + i is replica r's agent i
        h = h.permute(0, 2, 3, 1).reshape(R * n, n_in, -1)
        if self.compute_dtype is not None:
            h = h.to(self.compute_dtype)
        with bf16_gemms(self.compute_dtype, x.device):
            out = agent_major_mlp(self.agent_layers(), h)  # [R*n, out, M/R]
        n_out = out.shape[1]
        out = out.view(R, n, n_out, -1).permute(0, 3, 1, 2)  # [R, M/R, n, out]
        return out.to(x.dtype).contiguous().view(*batch, n, n_out)
