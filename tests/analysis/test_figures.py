"""Heatmaps a person can read and the rollout GIF: checked on the figure objects and the files."""
from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure
from PIL import Image

from torchrl_damac.analysis.plots import plot_heatmaps
from torchrl_damac.analysis.video import episode_frames, write_gif
from torchrl_damac.envs import get_scenario
from torchrl_damac.envs.render import AGENT_COLOURS
from torchrl_damac.analysis.plots import heatmap_stages


@pytest.fixture
def saved_figures(monkeypatch):
    figures = []
    original = Figure.savefig

    def keep(fig, *args, **kwargs):
        figures.append(fig)
        return original(fig, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    return figures


def test_heatmaps_have_a_colour_bar_areas_and_an_empty_floor(tmp_path, saved_figures):
    scenario = get_scenario("bottleneck")
    rng = np.random.default_rng(0)
    stages = [rng.uniform(-0.5, 0.5, size=(4, 50, 3, 2)) * k for k in (1, 2, 3)]
    plot_heatmaps(scenario, stages, ["a", "b", "c"], tmp_path / "h.png")
    fig, = saved_figures
    panels = [ax for ax in fig.axes if ax.get_title() in ("a", "b", "c")]
    assert len(panels) == 3 and len(fig.axes) == 4  # three panels and one colour bar
    colour_bar = next(ax for ax in fig.axes if ax not in panels)
    assert "log" in colour_bar.get_ylabel()
    images = [ax.get_images()[0] for ax in panels]
    assert len({(im.norm.vmin, im.norm.vmax) for im in images}) == 1  # one scale for all panels
    counts = images[0].get_array()
    assert np.ma.is_masked(counts) and counts.mask.sum() > 0  # unvisited cells are masked (floor colour)
    assert float(counts.min()) >= 1.0
    n_boxes = len(scenario.wall_boxes) + sum(len(r.spawn) + len(r.goal) for r in scenario.routes)
    assert all(len(ax.patches) == n_boxes for ax in panels)  # walls, spawn and goal outlines


def test_heatmap_stages_are_distinct_evaluations():
    assert heatmap_stages(5) == [("(a) early", 0), ("(b) middle", 2), ("(c) late", 4)]
    assert heatmap_stages(3) == [("(a) early", 0), ("(b) middle", 1), ("(c) late", 2)]
    assert heatmap_stages(2) == [("(a) early", 0), ("(b) middle", 1)]
    assert heatmap_stages(1) == [("(a) early", 0)]


def test_gif_holds_the_episode_drawn_by_the_renderer(tmp_path):
    scenario = get_scenario("bottleneck")
    T = 30
    start = np.array([[-1.0, 1.0], [0.0, 1.0], [1.0, 1.0]])
    positions = start[None] + np.linspace(0, -1.5, T)[:, None, None] * np.array([0.0, 1.0])
    goals = np.repeat(np.array([[-1.0, -1.0], [0.0, -1.0], [1.0, -1.0]])[None], T, axis=0)
    frames = episode_frames(scenario, positions, goals, every=3)
    assert frames.shape[0] == 10 and frames.dtype == np.uint8
    path = write_gif(frames, tmp_path / "rollout.gif")
    gif = Image.open(path)
    assert gif.format == "GIF" and gif.n_frames == 10 and gif.info["loop"] == 0
    gif.seek(9)
    last = np.asarray(gif.convert("RGB"))
    np.testing.assert_array_equal(last, frames[-1])
    assert (last == AGENT_COLOURS[0]).all(-1).any()  # agent 0 is drawn in its colour
    with pytest.raises(ValueError, match="positions and goals must both be"):
        episode_frames(scenario, positions[0], goals[0])


def test_gif_frames_carry_a_step_counter_on_every_frame():
    """Agents standing still: consecutive frames differ only in the counter's corner, "step t / T"."""
    scenario = get_scenario("bottleneck")
    T = 12
    positions = np.repeat(np.array([[-1.0, 1.0], [0.0, 1.0], [1.0, 1.0]])[None], T + 1, axis=0)
    goals = np.repeat(np.array([[-1.0, -1.0], [0.0, -1.0], [1.0, -1.0]])[None], T + 1, axis=0)
    frames = episode_frames(scenario, positions, goals, every=3)  # steps 0, 3, 6, 9, 12
    assert frames.shape[0] == 5
    H, W = frames.shape[1:3]
    corner = (slice(0, H // 8), slice(0, W // 2))
    for a, b in zip(frames[:-1], frames[1:]):
        changed = (a != b).any(-1)
        assert changed[corner].any()  # the counter moved on
        changed[corner] = False
        assert not changed.any()  # nothing else did
    white = (frames[:, corner[0], corner[1]] == 255).all(-1)
    assert white.any(axis=(1, 2)).all()  # white text on every frame
    plain = episode_frames(scenario, positions, goals, every=3, counter=False)
    assert (plain[0] == plain[-1]).all()
