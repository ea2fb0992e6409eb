"""WallMapLambda: lambda for any env from a WallMap, read from keys or by a function."""
from __future__ import annotations

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs

from torchrl_damac import make_env
from torchrl_damac.domain import AStarLambda, LambdaField, WallMap, WallMapLambda

ROOM = WallMap((0.0, 0.0, 3.0, 1.0), boxes=[(1.4, 0.0, 1.6, 0.6)], agent_radius=0.1, cell_size=0.1,
               name="room")


def batch(n_envs=4, n_agents=3, seed=0):
    gen = torch.Generator().manual_seed(seed)
    scale = torch.tensor([3.0, 1.0])
    return TensorDict({"pos": torch.rand(n_envs, n_agents, 2, generator=gen) * scale,
                       "goal": torch.rand(n_envs, n_agents, 2, generator=gen) * scale}, batch_size=[n_envs])


def test_keys_and_a_reader_give_the_same_lambda():
    td = batch()
    by_keys = WallMapLambda(ROOM, position_key="pos", goal_key="goal", out_key="lam")(td.clone())["lam"]
    seen = []

    def read(tensordict, env):
        seen.append(env)
        return tensordict["pos"], tensordict["goal"]

    by_reader = WallMapLambda(ROOM, read=read, out_key="lam")(td.clone())["lam"]
    assert by_keys.shape == (4, 3, 1) and torch.equal(by_keys, by_reader) and seen == [None]


def test_lambda_matches_the_field():
    td = batch()
    lam = WallMapLambda(ROOM, position_key="pos", goal_key="goal", out_key="lam")(td)["lam"].squeeze(-1)
    field = LambdaField(ROOM)
    for e in range(4):
        for i in range(3):
            grid = field.lambda_grid(td["goal"][e, i].numpy())
            row, col = field.grid.cell_of(td["pos"][e, i].numpy())
            want = grid[row, col]
            if np.isnan(want):  # a position in a blocked cell reads its nearest free cell
                flat = field.grid.nearest_free[row * field.grid.shape[1] + col]
                want = grid.reshape(-1)[field.grid.free_cells[flat]]
            assert lam[e, i].item() == pytest.approx(float(want), abs=1e-6)


def test_in_one_of_our_envs_it_is_astar_lambda():
    env = make_env("open_room", num_envs=3, seed=0)
    ours = TransformedEnv(env, WallMapLambda(WallMap.from_scenario(env.scenario)))
    check_env_specs(ours)
    td = ours.rollout(5, break_when_any_done=False)
    expected = AStarLambda(env.scenario).lookup(td["agents", "position"], td["agents", "goal"])
    assert torch.equal(td["agents", "lambda"].squeeze(-1), expected)


def test_a_reader_sees_the_env():
    env = make_env("open_room", num_envs=2, seed=0)
    seen = []

    def read(tensordict, base):
        seen.append(base)
        return tensordict["agents", "position"], tensordict["agents", "goal"]

    transformed = TransformedEnv(env, WallMapLambda(env.scenario, read=read,
                                                    shape_key=("agents", "observation")))
    assert transformed.observation_spec["agents", "lambda"].shape == (2, 1, 1)
    transformed.reset()
    assert seen and all(base is env for base in seen)


def test_several_layouts_on_one_grid():
    other = ROOM.replace(boxes=((1.4, 0.4, 1.6, 1.0),), name="other")
    lam = WallMapLambda(ROOM, position_key="pos", goal_key="goal")
    assert lam.add_layout(other) == 1 and lam.n_layouts == 2
    td = batch()
    layout = torch.tensor([0, 1, 1, 0])
    mixed = lam.lookup(td["pos"], td["goal"], layout)
    alone = [WallMapLambda(m).lookup(td["pos"], td["goal"]) for m in (ROOM, other)]
    assert torch.equal(mixed, torch.where(layout[:, None] == 0, alone[0], alone[1]))
    with pytest.raises(ValueError, match="every layout of a WallMapLambda must have the first one's"):
        lam.add_layout(ROOM.replace(cell_size=0.2))


def test_bad_inputs():
    with pytest.raises(TypeError, match="read must be a function"):
        WallMapLambda(ROOM, read="positions")
    with pytest.raises(ValueError, match=r"must both have shape \[\*B, n, 2\]"):
        WallMapLambda(ROOM).lookup(torch.zeros(2, 3, 2), torch.zeros(2, 3, 3))
