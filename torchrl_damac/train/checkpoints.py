"""Checkpoint files: written atomically, read with an error that says what was expected."""
from __future__ import annotations

import os
from pathlib import Path

__all__ = ["CHECKPOINT_KEYS", "FINISHED_MARKER", "buffer_state", "inspect_checkpoint", "read_checkpoint",
           "restore_buffer", "write_checkpoint"]

#: written into a run directory when a run has trained all its episodes: ``{"episodes", "env_steps",
#: "updates", "provenance"}``; with it, ``resume=auto`` skips the run even if its checkpoint.pt was not kept
FINISHED_MARKER = "finished.json"
#: what every checkpoint of the Trainer holds (``Trainer.save_checkpoint``)
CHECKPOINT_KEYS = ("config", "counters", "loss", "optimisers", "env", "torch_rng")


def write_checkpoint(state: dict, path: Path) -> Path:
    """``torch.save`` to ``path`` through a temporary file: a crash mid-write keeps the previous one."""
    import torch

    tmp = path.with_suffix(".tmp")
    torch.save(state, tmp)
    os.replace(tmp, path)
    return path


def read_checkpoint(path, *, mmap: bool = False) -> dict:
    """The state in ``path`` (a run directory holding ``checkpoint.pt``, or the file)."""
    path = Path(path)
    if path.is_dir():
        path = path / "checkpoint.pt"
    if not path.exists():
        raise FileNotFoundError(f"resume={str(path)!r}: no checkpoint there (expected a run directory "
                                f"holding checkpoint.pt, or the file itself)")
    import torch

    return torch.load(path, weights_only=False, mmap=mmap, map_location="cpu" if mmap else None)


def inspect_checkpoint(path, resume=None) -> dict:
    """The state in the checkpoint file ``path``, read lazily (memory-mapped), or ``ValueError`` in one line
    when it is empty, damaged or not a checkpoint of the Trainer; nothing is written or removed."""
    path = Path(path)
    where = f"resume={str(resume if resume is not None else path)!r}: {path.name}"
    remedy = "restore a copy, or delete it"
    if path.stat().st_size == 0:
        raise ValueError(f"{where} is empty: {remedy}")
    try:
        import torch

        state = torch.load(path, mmap=True, weights_only=False, map_location="cpu")
    except Exception as err:  # a damaged zip, a truncated pickle, another format: torch names it in many ways
        raise ValueError(f"{where} is damaged ({type(err).__name__}): {remedy}") from None
    missing = [k for k in CHECKPOINT_KEYS if not isinstance(state, dict) or k not in state]
    if missing:
        raise ValueError(f"{where} is not damac-train's (no {missing[0]!r}): {remedy}")
    return state


def buffer_state(buffer):
    """What a replay buffer holds (its filled storage and writer position), or ``None`` when empty."""
    if buffer is None or not len(buffer):
        return None
    storage = buffer.storage
    return {"data": storage[: len(storage)].clone(), "writer": buffer._writer.state_dict()}


def restore_buffer(buffer, state) -> None:
    if state is not None:
        buffer.extend(state["data"])
        buffer._writer.load_state_dict(state["writer"])
