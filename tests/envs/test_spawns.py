"""Episode starts without overlapping agents (the default), and MPE's independent draws as an option."""
from __future__ import annotations

import pytest
import torch

from torchrl_damac import make_env
from torchrl_damac.envs import Scenario


def overlap_share(positions: torch.Tensor, radius: float) -> float:
    """Share of envs ``[B, n, 2]`` with a pair of agents closer than ``2 r``, by brute force over pairs."""
    B, n, _ = positions.shape
    hit = torch.zeros(B, dtype=torch.bool)
    for i in range(n):
        for j in range(i + 1, n):
            hit |= (positions[:, i] - positions[:, j]).norm(dim=-1) < 2 * radius
    return float(hit.float().mean())


@pytest.mark.parametrize("name, mpe_share", [("bottleneck", 0.14), ("crossing_corridor", 0.40)])
def test_no_start_overlaps_by_default(name, mpe_share):
    env = make_env(name, num_envs=2000, seed=0)
    r = env.scenario.agent_radius
    assert overlap_share(env.reset()["agents", "position"], r) == 0.0
    mask = torch.zeros(2000, 1, dtype=torch.bool)
    mask[::2] = True  # a partial reset draws separated starts too
    td = env.reset(env.reset().set("_reset", mask))
    assert overlap_share(td["agents", "position"], r) == 0.0
    independent = make_env(name, num_envs=2000, seed=0, separate_spawns=False)
    assert overlap_share(independent.reset()["agents", "position"], r) == pytest.approx(mpe_share, abs=0.03)


def test_separated_starts_stay_in_the_spawn_area():
    env = make_env("bottleneck", num_envs=500, seed=1)
    pos = env.reset()["agents", "position"]
    (x0, y0, x1, y1), = env.scenario.routes[0].spawn
    r = env.scenario.agent_radius
    assert bool(((pos[..., 0] >= x0 + r) & (pos[..., 0] <= x1 - r) & (pos[..., 1] >= y0 + r)
                 & (pos[..., 1] <= y1 - r)).all())


def test_too_crowded_a_spawn_area_is_named():
    crowded = Scenario.from_ascii("crowded", "####\n#SG#\n####", routes=[("S", "G")], n_agents=3,
                                  agent_radius=0.075, max_steps=10)
    with pytest.raises(RuntimeError, match="too small for 3 discs"):
        make_env(crowded, num_envs=2, seed=0).reset()
    make_env(crowded, num_envs=2, seed=0, separate_spawns=False).reset()


def test_from_ascii_names_missing_options():
    with pytest.raises(ValueError, match=r"needs \['n_agents'\]"):
        Scenario.from_ascii("room", "####\n#SG#\n####", routes=[("S", "G")], agent_radius=0.075, max_steps=10)
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['n_agent'\]"):
        Scenario.from_ascii("room", "####\n#SG#\n####", routes=[("S", "G")], n_agent=2, agent_radius=0.075,
                            max_steps=10)
