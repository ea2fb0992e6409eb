"""Checkpoint files: written atomically, read with an error that says what was expected.

A run directory holds ``checkpoint.pt``, the latest state (with the replay buffer where
``train.checkpoint_buffer`` keeps it), and, as ``train.keep_checkpoints`` / ``train.keep_best`` ask, the
*snapshots* of :data:`SNAPSHOT_DIR`: ``episode_<N:07d>.pt`` at each checkpoint and ``best.pt`` (its episode
and return in ``best.json``, its actor alone in ``best_policy.pt``), each the same state without the replay
buffer.
"""
from __future__ import annotations

import os
from pathlib import Path

__all__ = ["BEST_INFO", "BEST_POLICY", "BEST_SNAPSHOT", "CHECKPOINT_KEYS", "FINISHED_MARKER", "SNAPSHOT_DIR",
           "buffer_state", "drop_snapshots_after", "inspect_checkpoint", "is_snapshot", "prune_snapshots",
           "read_checkpoint", "restore_buffer", "run_dir_of", "snapshot_path", "write_checkpoint"]

#: written into a run directory when a run has trained all its episodes: ``{"episodes", "env_steps",
#: "updates", "provenance"}``; with it, ``resume=auto`` skips the run even if its checkpoint.pt was not kept
FINISHED_MARKER = "finished.json"
#: what every checkpoint of the Trainer holds (``Trainer.save_checkpoint``)
CHECKPOINT_KEYS = ("config", "counters", "loss", "optimisers", "env", "torch_rng")
#: the folder of a run directory holding its snapshots
SNAPSHOT_DIR = "checkpoints"
#: the snapshot of the best greedy evaluation (``train.keep_best``), its ``{"episode", "return"}`` and its
#: actor alone (a ``policy.pt``: ``load_policy`` and ``damac-eval`` read it)
BEST_SNAPSHOT, BEST_INFO, BEST_POLICY = "best.pt", "best.json", "best_policy.pt"


def snapshot_path(run_dir, episode: int) -> Path:
    """``<run_dir>/checkpoints/episode_<N:07d>.pt``: the snapshot after ``episode`` episodes."""
    return Path(run_dir) / SNAPSHOT_DIR / f"episode_{episode:07d}.pt"


def is_snapshot(path) -> bool:
    """Whether ``path`` is a snapshot file (``<run>/checkpoints/*.pt``), not a run's ``checkpoint.pt``."""
    path = Path(path)
    return path.suffix == ".pt" and path.parent.name == SNAPSHOT_DIR and not path.is_dir()


def run_dir_of(resume) -> Path:
    """The run directory a ``resume=`` path belongs to: the directory itself, the one holding its
    ``checkpoint.pt``, or the one whose ``checkpoints/`` holds the snapshot."""
    path = Path(resume)
    if path.is_dir():
        return path
    return path.parent.parent if is_snapshot(path) else path.parent


def _snapshot_episode(path: Path) -> int:
    return int(path.stem.split("_")[1])


def prune_snapshots(run_dir, keep: int) -> None:
    """Keep the last ``keep`` ``episode_*.pt`` snapshots of ``run_dir`` (all for ``keep=-1``)."""
    if keep < 0:
        return
    files = sorted((Path(run_dir) / SNAPSHOT_DIR).glob("episode_*.pt"), key=_snapshot_episode)
    for path in files[: max(len(files) - keep, 0)]:
        path.unlink(missing_ok=True)


def drop_snapshots_after(run_dir, episode: int) -> None:
    """A run continued in place from an earlier checkpoint: remove the snapshots (and the best one) taken
    after ``episode``, as its tables lose the rows after it; the continued run takes them again."""
    import json

    folder = Path(run_dir) / SNAPSHOT_DIR
    for path in folder.glob("episode_*.pt"):
        if _snapshot_episode(path) > episode:
            path.unlink()
    info = folder / BEST_INFO
    if info.exists() and json.loads(info.read_text())["episode"] > episode:
        (folder / BEST_SNAPSHOT).unlink(missing_ok=True)
        (folder / BEST_POLICY).unlink(missing_ok=True)
        info.unlink()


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
