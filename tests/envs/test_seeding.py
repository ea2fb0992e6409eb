"""Seeding: the same seed gives identical trajectories (over auto-resets), a different seed does not."""
import pytest
import torch

from torchrl_damac import make_env

pytestmark = pytest.mark.slow  # 1000-step trajectories, repeated (8-31 s each)

SCENARIO_NAMES = ["bottleneck", "crossing_corridor"]
STEPS, B = 1000, 4


def trajectory(env, steps=STEPS, action_seed=123):
    """Run ``steps`` steps of seeded random actions through ``step_and_maybe_reset``.

    Returns positions ``[T, B, n, 2]``, observations ``[T, B, n, obs_dim]``, rewards ``[T, B, n, 1]``
    and truncation flags ``[T, B, 1]`` of the ``"next"`` states.
    """
    gen = torch.Generator().manual_seed(action_seed)
    n = env.scenario.n_agents
    td = env.reset()
    pos, obs, rew, trunc = [], [], [], []
    for _ in range(steps):
        td["agents", "action"] = torch.randint(0, 5, (env.batch_size[0], n), generator=gen)
        out, td = env.step_and_maybe_reset(td)
        nxt = out["next"]
        pos.append(nxt["agents", "position"])
        obs.append(nxt["agents", "observation"])
        rew.append(nxt["agents", "reward"])
        trunc.append(nxt["truncated"])
    return torch.stack(pos), torch.stack(obs), torch.stack(rew), torch.stack(trunc)


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_same_seed_same_trajectory_different_seed_differs(name):
    first = trajectory(make_env(name, num_envs=B, seed=7))
    second = trajectory(make_env(name, num_envs=B, seed=7))
    for a, b in zip(first, second):
        assert torch.equal(a, b)
    episodes_ended = first[3].sum()  # truncations, each followed by an auto-reset
    assert episodes_ended >= B * (STEPS // make_env(name, num_envs=1).scenario.max_steps)
    other = trajectory(make_env(name, num_envs=B, seed=8), steps=50)
    assert not torch.allclose(first[0][:50], other[0])
    assert not torch.allclose(first[0][0], other[0][0])  # already the first step differs


def test_set_seed_reproduces_constructor_seed():
    a = trajectory(make_env("bottleneck", num_envs=B, seed=5), steps=300)
    env = make_env("bottleneck", num_envs=B)
    env.set_seed(5)
    b = trajectory(env, steps=300)
    for x, y in zip(a, b):
        assert torch.equal(x, y)


def test_float64_seeded_runs_repeat():
    a = trajectory(make_env("crossing_corridor", num_envs=2, seed=1, dtype=torch.float64), steps=200)
    b = trajectory(make_env("crossing_corridor", num_envs=2, seed=1, dtype=torch.float64), steps=200)
    for x, y in zip(a, b):
        assert torch.equal(x, y)
