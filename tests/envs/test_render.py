"""Rendering: uint8 frames of the right size and content, and TorchRL's PixelRenderTransform on the env."""
import numpy as np
import pytest
import torch
from torchrl.envs import TransformedEnv
from torchrl.record import PixelRenderTransform

from torchrl_damac import make_env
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
    # each agent's centre shows its colour, in every env
    pos = td["agents", "position"].numpy()
    for b in range(B):
        for i in range(env.scenario.n_agents):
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
