"""Rendering: uint8 frames of the right size and content, and TorchRL's PixelRenderTransform on the env."""
import numpy as np
import pytest
import torch
from torchrl.envs import TransformedEnv
from torchrl.record import PixelRenderTransform

from torchrl_damac import get_scenario, make_env
from torchrl_damac.envs.render import AGENT_COLOURS


def pixel(scenario, x, y, ppu):
    """(row, col) of the pixel holding world point (x, y); row 0 is the top of the world."""
    x0, _, _, y1 = scenario.bounds
    return int((y1 - y) * ppu), int((x - x0) * ppu)


@pytest.mark.parametrize("name", ["bottleneck", "crossing_corridor"])
def test_render_frames(name):
    B, ppu = 3, 40
    env = make_env(name, num_envs=B, seed=0)
    td = env.reset()
    frames = env.render(mode="rgb_array", pixels_per_unit=ppu)
    x0, y0, x1, y1 = env.scenario.bounds
    assert isinstance(frames, np.ndarray) and frames.dtype == np.uint8
    assert frames.shape == (B, round((y1 - y0) * ppu), round((x1 - x0) * ppu), 3)
    # every wall box's centre has one colour (the wall's), and it is not the colour of an agent
    wall_colours = {tuple(frames[0][pixel(env.scenario, (b[0] + b[2]) / 2, (b[1] + b[3]) / 2, ppu)])
                    for b in env.scenario.wall_boxes}
    assert len(wall_colours) == 1
    # each agent's centre shows its colour, in every env (unless a goal, drawn above the agents, covers it)
    pos, goal = td["agents", "position"].numpy(), td["agents", "goal"].numpy()
    for b in range(B):
        for i in range(env.scenario.n_agents):
            if (np.linalg.norm(goal[b] - pos[b, i], axis=-1) < env.scenario.agent_radius).any():
                continue
            assert tuple(frames[b][pixel(env.scenario, *pos[b, i], ppu)]) == tuple(AGENT_COLOURS[i]), (b, i)
    assert wall_colours.isdisjoint({tuple(c) for c in AGENT_COLOURS[: env.scenario.n_agents]})
    single = env.render(mode="rgb_array", env_index=1, pixels_per_unit=ppu)
    assert np.array_equal(single, frames[1])


def test_pixel_render_transform_rollout():
    env = TransformedEnv(make_env("bottleneck", num_envs=2, seed=0), PixelRenderTransform())
    rollout = env.rollout(4)
    pixels = rollout["pixels"]
    assert pixels.dtype == torch.uint8 and pixels.shape[:2] == (2, 4) and pixels.shape[-1] == 3
    assert rollout["next", "pixels"].shape == pixels.shape
    assert not torch.equal(rollout["next", "pixels"][:, -1], pixels[:, 0])  # the agents moved


def test_a_goal_stays_visible_while_an_agent_sits_on_it():
    """Goals are drawn above the agents with a dark outline: on another agent the goal's centre keeps its
    own colour, and on its own agent (the same colour) the outline still shows."""
    from torchrl_damac.envs.render import render_frames

    scenario, ppu = get_scenario("bottleneck"), 96
    goals = np.array([[[-1.0, -1.0], [0.0, -1.0], [1.0, -1.0]]])
    pos = np.array([[[-1.2, 1.0], [-1.0, -1.0], [1.0, -1.0]]])  # 1 on agent 0's goal, 2 on its own
    frame = render_frames(scenario, pos, goals, ppu)[0]
    assert tuple(frame[pixel(scenario, -1.0, -1.0, ppu)]) == tuple(AGENT_COLOURS[0])  # goal 0 above agent 1
    goal_radius = 0.45 * scenario.agent_radius
    ring = frame[pixel(scenario, 1.0 + goal_radius + 0.75 / ppu, -1.0, ppu)]  # just outside goal 2's disc
    assert tuple(ring) not in {tuple(AGENT_COLOURS[2]), tuple(frame[pixel(scenario, 1.0, 1.0, ppu)])}
    assert tuple(frame[pixel(scenario, 1.0, -1.0, ppu)]) == tuple(AGENT_COLOURS[2])
    assert tuple(frame[pixel(scenario, -1.2, 1.0, ppu)]) == tuple(AGENT_COLOURS[0])  # agents keep colour


def test_frames_paint_walls_and_floor_in_the_figures_colours():
    """The GIF frames (numpy) and the matplotlib figures (torchrl_damac.drawing) show one wall colour and
    one floor colour."""
    from matplotlib.colors import to_rgb

    from torchrl_damac.drawing import FLOOR_COLOUR, WALL_COLOUR
    from torchrl_damac.envs.render import render_frames

    scenario, ppu = get_scenario("bottleneck"), 40
    gx0, gy0, gx1, gy1 = scenario.routes[0].goal[0]
    sx0, sy0, sx1, sy1 = scenario.routes[0].spawn[0]
    at_goal = np.full((1, scenario.n_agents, 2), ((gx0 + gx1) / 2, (gy0 + gy1) / 2))  # agents and goals there
    frame = render_frames(scenario, at_goal, at_goal, ppu)[0]
    wx0, wy0, wx1, wy1 = scenario.wall_boxes[0]
    rgb = lambda colour: tuple(round(255 * c) for c in to_rgb(colour))  # noqa: E731
    assert tuple(frame[pixel(scenario, (wx0 + wx1) / 2, (wy0 + wy1) / 2, ppu)]) == rgb(WALL_COLOUR)
    assert tuple(frame[pixel(scenario, (sx0 + sx1) / 2, (sy0 + sy1) / 2, ppu)]) == rgb(FLOOR_COLOUR)


def test_rotated_walls_are_painted_where_their_rectangle_is():
    """A task with walls of any direction (a VMAS task's ``wall_segments``): the frame's wall pixels are the
    pixel centres inside each rotated rectangle, as matplotlib's point-in-polygon test finds them."""
    from types import SimpleNamespace

    from matplotlib.path import Path as PolygonPath

    from torchrl_damac.domain.walls import Segment
    from torchrl_damac.envs.render import _segment_mask, render_frames

    walls = (Segment((1.0, 0.5), 1.2, 0.6, 0.1), Segment((2.2, 0.4), 0.5, -1.1, 0.3))
    xs, ys = np.linspace(0.01, 2.99, 150), np.linspace(0.99, 0.01, 50)
    points = np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2)
    expected = np.zeros(len(points), dtype=bool)
    for wall in walls:
        expected |= PolygonPath(wall.corners()).contains_points(points)
    assert np.array_equal(_segment_mask(walls, xs, ys).reshape(-1), expected) and expected.sum() > 100
    task = SimpleNamespace(bounds=(0.0, 0.0, 3.0, 1.0), wall_boxes=(), wall_segments=walls, agent_radius=0.05)
    frame = render_frames(task, np.full((1, 1, 2), -5.0), np.full((1, 1, 2), -5.0), pixels_per_unit=50)[0]
    assert (frame != frame[0, 0]).any(-1).sum() == _segment_mask(
        walls, (np.arange(150) + 0.5) / 50, 1.0 - (np.arange(50) + 0.5) / 50).sum()
