"""The settings an algorithm's networks share, as one value handed to every network builder."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch

__all__ = ["NetworkSpec"]


@dataclass(frozen=True)
class NetworkSpec:
    """What every network of one algorithm has in common; the builders (``make_actor``, ``make_critic``,
    ``make_attention_critic``, ``make_maddpg_critic``) take it as ``spec=`` and read the fields they use.

    Attributes:
        num_cells: width of each hidden layer (128 in the paper).
        depth: number of hidden layers (2 in the paper).
        share_params: one network for all agents (``True``) or one per agent (``False``).
        device: where the parameters live.
        compute_dtype: ``None`` (float32) or ``torch.bfloat16`` for the batched MLPs' GEMMs and activations
            (see :class:`~torchrl_damac.modules.batched_mlp.BatchedMultiAgentMLP`).
        replicas: independent copies side by side, on replica-major batches (see
            :mod:`torchrl_damac.replica_layout`); 1: one copy.

    Examples:
        >>> from torchrl_damac.modules import make_actor, make_critic
        >>> spec = NetworkSpec(num_cells=64, replicas=2)
        >>> actor, critic = make_actor(3, 18, 5, spec=spec), make_critic(3, 18, 5, spec=spec)
        >>> actor.module[0].module.n_agents  # 2 replicas of 3 agents' networks
        6
    """

    num_cells: int = 128
    depth: int = 2
    share_params: bool = False
    device: torch.device | str = "cpu"
    compute_dtype: torch.dtype | None = None
    replicas: int = 1

    @classmethod
    def resolve(cls, spec: NetworkSpec | None, builder: str, **keywords) -> NetworkSpec:
        """The settings a builder uses: ``spec``, or without one its own ``keywords`` (each a field).

        A keyword given beside ``spec`` must be left at its default or equal the spec's: otherwise a
        ``TypeError`` names it (one setting, one place)."""
        if spec is None:
            return cls(**keywords)
        if not isinstance(spec, cls):
            raise TypeError(f"{builder}: spec must be a NetworkSpec, got {type(spec).__name__}")
        defaults = {f.name: f.default for f in dataclasses.fields(cls)}
        clashing = [k for k, v in keywords.items()
                    if not _same(k, v, defaults[k]) and not _same(k, v, getattr(spec, k))]
        if clashing:
            given = ", ".join(f"{k}={keywords[k]!r}" for k in clashing)
            raise TypeError(f"{builder}: {given} given beside spec={spec!r}: set it in the spec or leave "
                            "spec out")
        return spec


def _same(key: str, a, b) -> bool:
    if key == "device":
        return torch.device(a) == torch.device(b)
    return a == b and type(a) is type(b)
