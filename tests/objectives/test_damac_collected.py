"""DAMACLoss on batches sampled from a replay buffer of data collected with TorchRL's Collector."""
from __future__ import annotations

import pytest
import torch
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.objectives import SoftUpdate

from torchrl_damac import make_env
from torchrl_damac.modules import make_actor, make_critic
from torchrl_damac.objectives import DAMACLoss

try:
    from torchrl_damac.domain import AStarLambda  # noqa: F401

    HAVE_ASTAR = True
except ImportError:  # pragma: no cover - the transform is written in parallel
    HAVE_ASTAR = False


def collect_into_buffer(env, actor, frames, seed=0, postproc=None):
    torch.manual_seed(seed)
    collector = Collector(env, actor, frames_per_batch=frames // 2, total_frames=frames, postproc=postproc,
                          auto_register_policy_transforms=False)
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(10_000), batch_size=64)
    for data in collector:
        assert data.batch_size == (env.batch_size[0], frames // 2 // env.batch_size[0])  # [num_envs, T]
        buffer.extend(data.reshape(-1))
    collector.shutdown()
    return buffer


def distance_utility(td):
    """A stand-in state utility in (0, 1]: 1 / (1 + |position - goal|), at the root and under "next"."""
    for prefix in ((), ("next",)):
        gap = td.get((*prefix, "agents", "position")) - td.get((*prefix, "agents", "goal"))
        td.set((*prefix, "agents", "lambda"), 1.0 / (1.0 + gap.norm(dim=-1, keepdim=True)))
    return td


def build_loss(env, **kw):
    n = env.scenario.n_agents
    obs_dim = env.full_observation_spec_unbatched["agents", "observation"].shape[-1]
    actor, critic = make_actor(n, obs_dim), make_critic(n, obs_dim)
    loss = DAMACLoss(actor, critic, **kw)
    loss.make_value_estimator(gamma=0.99)
    return actor, loss, SoftUpdate(loss, tau=1e-3)


def check_loss_on_sample(loss, updater, sample, beta):
    out = loss(sample)
    assert all(torch.isfinite(out[k]) for k in loss.out_keys)
    assert sample["td_error"].shape == (64,) and (sample["td_error"] >= 0).all()
    expected_term = beta * sample["next", "agents", "lambda"].mean()
    torch.testing.assert_close(out["lambda_term"], expected_term)
    optim = torch.optim.Adam(loss.parameters(), lr=1e-3)
    (out["loss_actor"] + out["loss_qvalue"]).backward()
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in loss.parameters())
    optim.step()
    updater.step()


def test_loss_on_replay_buffer_of_collected_data_with_written_lambda():
    env = make_env("bottleneck", num_envs=4, seed=0, max_steps=10)  # short episodes: truncations in the data
    actor, loss, updater = build_loss(env, beta=1.0)
    # lambda of o_t and o_{t+1} written by a collector postproc
    buffer = collect_into_buffer(env, actor, frames=80, postproc=distance_utility)
    sample = buffer.sample()
    check_loss_on_sample(loss, updater, sample, beta=1.0)

    # the env's time limit is `truncated`: those targets bootstrap (y != r + beta * lambda)
    everything = buffer[:]
    truncated = everything["next", "truncated"].squeeze(-1)
    assert truncated.any() and not everything["next", "terminated"].any()
    target = loss.qvalue_loss(everything)[1]["target"]
    immediate = everything["next", "agents", "reward"] + everything["next", "agents", "lambda"]
    assert (target[truncated] - immediate[truncated]).abs().min() > 0


@pytest.mark.skipif(not HAVE_ASTAR, reason="torchrl_damac.domain.AStarLambda is not available")
def test_loss_on_replay_buffer_of_astar_lambda_data():
    env = make_env("bottleneck", num_envs=4, seed=1, domain_knowledge=True)
    actor, loss, updater = build_loss(env, beta=1.0, lambda_reading="next")
    sample = collect_into_buffer(env, actor, frames=80, seed=1).sample()
    for key in (("agents", "lambda"), ("next", "agents", "lambda")):
        lam = sample[key]
        assert lam.shape == (64, 3, 1) and (lam > 0).all() and (lam <= 1).all()
    check_loss_on_sample(loss, updater, sample, beta=1.0)
    obs_dim = sample["agents", "observation"].shape[-1]
    current = DAMACLoss(actor, make_critic(3, obs_dim), lambda_reading="current")
    SoftUpdate(current, tau=1e-3)
    torch.testing.assert_close(current(sample)["lambda_term"], sample["agents", "lambda"].mean())


def test_priorities_feed_a_prioritized_buffer():
    """The per-sample priority ``td_error`` [B] is what TorchRL's prioritized buffer reads back."""
    from torchrl.data import TensorDictPrioritizedReplayBuffer

    try:
        buffer = TensorDictPrioritizedReplayBuffer(alpha=0.7, beta=0.5, storage=LazyTensorStorage(1000),
                                                   batch_size=64, priority_key="td_error")
    except RuntimeError as err:  # torchrl's C++ extension is broken against this torch build
        pytest.skip(f"prioritized sampler unavailable: {err}")
    env = make_env("bottleneck", num_envs=4, seed=2, max_steps=10)
    actor, loss, updater = build_loss(env, beta=1.0)
    data = collect_into_buffer(env, actor, frames=80, seed=2, postproc=distance_utility)[:]
    buffer.extend(data)
    sample = buffer.sample()
    loss(sample)
    buffer.update_tensordict_priority(sample)
    assert sample["td_error"].shape == (64,)
