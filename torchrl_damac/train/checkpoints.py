"""Checkpoint files: written atomically, read with an error that says what was expected."""
from __future__ import annotations

import os
from pathlib import Path

import torch

__all__ = ["buffer_state", "read_checkpoint", "restore_buffer", "write_checkpoint"]


def write_checkpoint(state: dict, path: Path) -> Path:
    """``torch.save`` to ``path`` through a temporary file: a crash mid-write keeps the previous one."""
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
    return torch.load(path, weights_only=False, mmap=mmap, map_location="cpu" if mmap else None)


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
