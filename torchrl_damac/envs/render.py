"""Rasterise navigation states into RGB frames with numpy (no display, no OpenGL).

Walls are dark boxes, each agent a disc of its radius and its goal a smaller disc of the same colour
(as in the paper's Fig. 1: large and small same-coloured circles). Goals are drawn above the agents,
with a dark outline, so a goal stays visible while an agent (its own, of the same colour, too) sits on it.
Frames may carry a label in their top left corner (the GIFs' step counter, ``"step t / T"``).
"""
from __future__ import annotations

import numpy as np

from ..scenario import Scenario

__all__ = ["AGENT_COLOURS", "render_frames"]

#: tab10-like palette, one colour per agent (cycled).
AGENT_COLOURS = np.array(
    [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
     (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207)],
    dtype=np.uint8,
)
_BACKGROUND = np.array((245, 245, 240), dtype=np.uint8)
_WALL = np.array((60, 60, 70), dtype=np.uint8)
_GOAL_OUTLINE = np.array((20, 20, 20), dtype=np.uint8)
_LABEL_TEXT = (255, 255, 255)


def _paint_discs(frames: np.ndarray, xs: np.ndarray, ys: np.ndarray, centres: np.ndarray, radius: float,
                 colours: np.ndarray) -> None:
    """Paint disc ``i`` of ``centres [B, n, 2]`` in ``colours[i]`` into ``frames [B, H, W, 3]`` in place; the
    highest index wins where discs overlap."""
    n = centres.shape[1]
    dx = xs[None, None, None, :] - centres[..., 0, None, None]  # [B, n, 1, W]
    dy = ys[None, None, :, None] - centres[..., 1, None, None]  # [B, n, H, 1]
    inside = dx * dx + dy * dy <= radius * radius  # [B, n, H, W]
    top = np.where(inside.any(1), n - 1 - np.argmax(inside[:, ::-1], axis=1), -1)  # [B, H, W]
    covered = top >= 0
    frames[covered] = colours[top[covered]]


def _draw_labels(frames: np.ndarray, labels) -> None:
    """Write ``labels[b]`` in white on a dark box in the top left corner of frame ``b``, in place."""
    from PIL import Image, ImageDraw, ImageFont

    if len(labels) != len(frames):
        raise ValueError(f"labels must be one per frame: {len(labels)} labels for {len(frames)} frames")
    height = frames.shape[1]
    try:
        font = ImageFont.load_default(size=max(10, height // 24))
    except TypeError:  # Pillow < 10.1: the fixed bitmap font
        font = ImageFont.load_default()
    for frame, label in zip(frames, labels):
        image = Image.fromarray(frame)
        draw = ImageDraw.Draw(image)
        draw.fontmode = "1"  # no antialiasing: the GIF palette keeps the frame's few colours
        x0, y0, x1, y1 = draw.textbbox((3, 2), str(label), font=font)
        draw.rectangle((0, 0, x1 + 3, y1 + 2), fill=tuple(int(v) for v in _WALL))
        draw.text((3, 2), str(label), fill=_LABEL_TEXT, font=font)
        frame[...] = np.asarray(image)


def _segment_mask(segments, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Pixels ``[H, W]`` (centres ``xs [W]``, ``ys [H]``) inside any rotated wall: within half its length
    along its direction and half its thickness across it."""
    if not segments:
        return np.zeros((len(ys), len(xs)), dtype=bool)
    # one [S, 1, 1] column per wall against the pixels' [1, H, W]
    centre = np.array([seg.centre for seg in segments], dtype=np.float64)  # [S, 2]
    rotation, length, thickness = (
        np.array([getattr(seg, k) for seg in segments], dtype=np.float64)[:, None, None]
        for k in ("rotation", "length", "thickness"))
    c, s = np.cos(rotation), np.sin(rotation)
    dx = xs[None, None, :] - centre[:, 0, None, None]  # [S, 1, W]
    dy = ys[None, :, None] - centre[:, 1, None, None]  # [S, H, 1]
    inside = (np.abs(dx * c + dy * s) <= length / 2) & (np.abs(-dx * s + dy * c) <= thickness / 2)
    return inside.any(0)


def render_frames(scenario: Scenario, pos: np.ndarray, goal: np.ndarray, pixels_per_unit: int = 64,
                  labels=None) -> np.ndarray:
    """Frames ``uint8 [B, H, W, 3]`` for agent positions and goals ``[B, n, 2]`` (world coordinates), with
    ``labels`` (``B`` strings, e.g. a step counter) in their top left corner if given."""
    x0, y0, x1, y1 = scenario.bounds
    W = max(1, int(round((x1 - x0) * pixels_per_unit)))
    H = max(1, int(round((y1 - y0) * pixels_per_unit)))
    xs = x0 + (np.arange(W) + 0.5) / pixels_per_unit
    ys = y1 - (np.arange(H) + 0.5) / pixels_per_unit  # image row 0 is the top of the world
    B, n = pos.shape[:2]
    frame = np.broadcast_to(_BACKGROUND, (H, W, 3)).copy()
    walls = np.asarray(scenario.wall_boxes, dtype=np.float64).reshape(-1, 4)
    in_x = (xs[None, :] >= walls[:, 0:1]) & (xs[None, :] <= walls[:, 2:3])  # [Wl, W]
    in_y = (ys[None, :] >= walls[:, 1:2]) & (ys[None, :] <= walls[:, 3:4])  # [Wl, H]
    wall_mask = (in_y[:, :, None] & in_x[:, None, :]).any(0)
    wall_mask |= _segment_mask(getattr(scenario, "wall_segments", ()), xs, ys)
    frame[wall_mask] = _WALL
    frames = np.broadcast_to(frame, (B, H, W, 3)).copy()
    colours = AGENT_COLOURS[np.arange(n) % len(AGENT_COLOURS)]  # [n, 3]
    _paint_discs(frames, xs, ys, pos, scenario.agent_radius, colours)
    # goals above the agents: a disc of the agent's colour in a dark outline, visible on any agent
    goal_radius = 0.45 * scenario.agent_radius
    outline = max(1.5 / pixels_per_unit, 0.3 * goal_radius)
    _paint_discs(frames, xs, ys, goal, goal_radius + outline, np.broadcast_to(_GOAL_OUTLINE, (n, 3)))
    _paint_discs(frames, xs, ys, goal, goal_radius, colours)
    if labels is not None:
        _draw_labels(frames, labels)
    return frames
