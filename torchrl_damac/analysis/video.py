"""Animated GIFs of episodes, drawn by the env's own renderer and written with Pillow (a matplotlib
dependency, so nothing new to install). For MP4 use TorchRL's ``VideoRecorder`` with torchcodec."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..envs.render import render_frames
from ..envs.scenario import Scenario

__all__ = ["episode_frames", "write_gif"]


def episode_frames(scenario: Scenario, positions: np.ndarray, goals: np.ndarray, pixels_per_unit: int = 96,
                   every: int = 1, counter: bool = True) -> np.ndarray:
    """Frames ``uint8 [T', H, W, 3]`` of one episode: positions and goals ``[T + 1, n, 2]`` (entry ``t`` after
    step ``t``, entry 0 the start), every ``every``-th step, each labelled ``"step t / T"`` (``counter``)."""
    positions, goals = np.asarray(positions, np.float64), np.asarray(goals, np.float64)
    if positions.ndim != 3 or positions.shape != goals.shape or positions.shape[-1] != 2:
        raise ValueError("positions and goals must both be [T, n, 2], "
                         f"got {positions.shape} and {goals.shape}")
    keep = np.arange(0, positions.shape[0], max(1, int(every)))
    labels = [f"step {t} / {positions.shape[0] - 1}" for t in keep] if counter else None
    return render_frames(scenario, positions[keep], goals[keep], pixels_per_unit, labels)


def write_gif(frames: np.ndarray, path, fps: float = 20.0) -> Path:
    """Write ``uint8 [T, H, W, 3]`` frames as a looping GIF at ``fps`` frames per second."""
    from PIL import Image

    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8 or not len(frames):
        raise ValueError("frames must be uint8 [T, H, W, 3] with T >= 1, "
                         f"got {frames.dtype} {list(frames.shape)}")
    images = [Image.fromarray(f) for f in frames]
    path = Path(path)
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(round(1000 / fps)), loop=0,
                   optimize=True)
    return path
