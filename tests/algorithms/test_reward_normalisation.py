"""MAAC's reward normalisation as a replay-buffer transform, against numpy: what a sample reads, what the
storage keeps (raw rewards), when the statistics are renewed, and each replica by its own column."""
from __future__ import annotations

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from torchrl_damac.algorithms import DamacConfig, MaacConfig, MaddpgConfig, build_algorithm
from torchrl_damac.algorithms.reward_normalisation import ReplayRewardNormalisation
from torchrl_damac.replica_layout import ReplicaLayout

KEY = ("next", "agents", "reward")
N_AGENTS = 3


def _transitions(rows: int, replicas: int, seed: int, constant_agent: bool = False) -> TensorDict:
    """``rows`` stored items (``[rows]``, or ``[rows, R]`` for R > 1) of rewards ``[n, 1]`` and lambdas;
    with ``constant_agent`` agent 0's reward never changes (its std is 0)."""
    g = torch.Generator().manual_seed(seed)
    batch = [rows] if replicas == 1 else [rows, replicas]
    reward = torch.randn(*batch, N_AGENTS, 1, generator=g) * 3.0 + torch.arange(N_AGENTS).view(N_AGENTS, 1)
    if replicas > 1:  # every replica its own scale, so that mixing columns would show
        reward = reward * torch.arange(1, replicas + 1).view(replicas, 1, 1)
    if constant_agent:
        reward[..., 0, :] = 2.5
    lam = torch.rand(*batch, N_AGENTS, 1, generator=g)
    return TensorDict({"next": TensorDict({"agents": TensorDict({"reward": reward, "lambda": lam},
                                                                [*batch, N_AGENTS])}, batch)}, batch)


def _buffer(replicas: int, capacity: int, batch: int = 16):
    layout = ReplicaLayout(replicas)
    buffer = layout.replay_buffer(capacity, batch, "cpu")
    transform = ReplayRewardNormalisation(buffer.storage, KEY, layout)
    buffer.append_transform(transform)
    return buffer, transform


def _numpy_stats(held: np.ndarray):
    """MAAC's statistics: mean and numpy's std (ddof 0) over the held items, std floored at 1e-8."""
    return held.mean(0), np.maximum(held.std(0), 1e-8)


@pytest.mark.parametrize("replicas", [1, 2])
def test_samples_are_normalised_by_what_the_buffer_holds_and_the_storage_keeps_raw_rewards(replicas):
    capacity = 40
    buffer, transform = _buffer(replicas, capacity)
    extends = [_transitions(25, replicas, seed=s, constant_agent=True) for s in range(3)]  # 75 > 40: wraps
    held = np.zeros((0, *extends[0].get(KEY).shape[1:]), dtype=np.float32)
    for data in extends:
        buffer.extend(data)
        held = np.concatenate([held, data.get(KEY).numpy()])[-capacity:]  # the newest `capacity` transitions
        mean, std = _numpy_stats(held)
        got_mean, got_std = transform.statistics()  # renewed by every extend
        np.testing.assert_allclose(got_mean.numpy(), mean, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(got_std.numpy(), std, rtol=1e-5, atol=1e-12)
    stored = buffer.storage[: len(buffer.storage)]
    raw = stored.get(KEY).numpy().copy()
    np.testing.assert_array_equal(np.sort(raw, axis=0), np.sort(held, axis=0))  # raw, whatever the order
    sample = buffer.sample()
    index = sample.get("index")  # [B] slots, or [R*B, 2] (slot, replica) pairs
    slot, column = (index, None) if replicas == 1 else (index[:, 0], index[:, 1])
    if replicas > 1:  # replica-major: rows [r*B, (r+1)*B) from column r
        assert torch.equal(column, torch.arange(replicas).repeat_interleave(16))
    picked = raw[slot.numpy()] if replicas == 1 else raw[slot.numpy(), column.numpy()]  # [R*B, n, 1]
    mean, std = _numpy_stats(raw)
    if replicas > 1:
        mean, std = mean[column.numpy()], std[column.numpy()]
    expected = (picked - mean) / std
    np.testing.assert_allclose(sample.get(KEY).numpy(), expected, rtol=1e-4, atol=1e-5)
    np.testing.assert_array_equal(sample.get(KEY).numpy()[:, 0], 0.0)  # the constant agent: (r - r) / 1e-8
    # lambda untouched, and the storage still holds the raw rewards after sampling
    lam = stored.get(("next", "agents", "lambda")).numpy()
    picked_lam = lam[slot.numpy()] if replicas == 1 else lam[slot.numpy(), column.numpy()]
    np.testing.assert_array_equal(sample.get(("next", "agents", "lambda")).numpy(), picked_lam)
    np.testing.assert_array_equal(buffer.storage[: len(buffer.storage)].get(KEY).numpy(), raw)


def test_reading_stored_items_through_the_buffer_normalises_each_column():
    buffer, _ = _buffer(2, 50)
    buffer.extend(_transitions(30, 2, seed=0))
    raw = buffer.storage[:30].get(KEY).numpy().copy()  # [30, R, n, 1]
    mean, std = _numpy_stats(raw)
    np.testing.assert_allclose(buffer[:30].get(KEY).numpy(), (raw - mean) / std, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(buffer[4].get(KEY).numpy(), (raw[4] - mean) / std, rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("config, normalises", [(MaacConfig, True), (DamacConfig, False),
                                                (lambda: DamacConfig(normalise_rewards=True), True),
                                                (MaddpgConfig, False)])
def test_the_algorithm_provides_the_transform_where_it_normalises(config, normalises):
    algorithm = build_algorithm(config(), N_AGENTS, 18, 5, replicas=2)
    buffer = algorithm.layout.replay_buffer(10, 4, "cpu")
    transform = algorithm.replay_transform(buffer.storage)
    assert isinstance(transform, ReplayRewardNormalisation) is normalises
    if normalises:
        assert transform.reward_key == KEY and transform.layout == ReplicaLayout(2)
