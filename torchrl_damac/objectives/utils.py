"""Small shape helpers shared by the multi-agent losses."""
from __future__ import annotations

import torch

__all__ = ["expand_to_agents"]


def expand_to_agents(flag: torch.Tensor, shape: torch.Size, name: str = "flag") -> torch.Tensor:
    """Broadcast a team-level entry ``[*B, 1]`` to the agents' reward shape ``[*B, n, 1]``.

    Environments report done/terminated once per environment (root ``[*B, 1]``) while rewards and
    values are per agent (``[*B, n, 1]``). A per-agent entry that already has ``shape`` is returned
    as it is, so a loss accepts both layouts and needs no postproc.

    Args:
        flag: ``[*B, 1]`` (team level) or ``[*B, n, 1]`` (per agent).
        shape: the per-agent target shape ``[*B, n, 1]``.
        name: what ``flag`` is, for the error message.

    Returns:
        ``flag`` expanded (a view, no copy) to ``shape``.
    """
    shape = torch.Size(shape)
    if flag.shape == shape:
        return flag
    batch, n = shape[:-2], shape[-2]
    if flag.shape == (*batch, 1):
        return flag.unsqueeze(-2).expand(shape)
    raise ValueError(
        f"{name} must have shape {list((*batch, 1))} (one per environment) or {list(shape)} (one per agent), "
        f"got {list(flag.shape)} (n_agents = {n})"
    )
