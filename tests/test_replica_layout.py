"""``ReplicaLayout``: every replica-aware operation, against independent computations (numpy, a single run
of each replica's rows), and one replica bit for bit as the plain single-run operation."""
from __future__ import annotations

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from torchrl_damac.replica_layout import ReplicaLayout, clip_grad_norm_per_replica_


@pytest.mark.parametrize("count", [0, -1, 1.5, True, "2"])
def test_a_bad_count_is_refused_by_name(count):
    with pytest.raises(ValueError, match=rf"replicas must be an integer >= 1, got {count!r}"):
        ReplicaLayout(count)


def test_seeds_and_loss_reduction():
    assert ReplicaLayout(1).seeds(5) == [5] and ReplicaLayout(3).seeds(5) == [5, 6, 7]
    assert ReplicaLayout(1).loss_reduction == "mean" and ReplicaLayout(2).loss_reduction == "none"


def test_one_replica_reduces_as_a_plain_run():
    x = torch.randn(48, 3, 1)
    layout = ReplicaLayout(1)
    assert torch.equal(layout.mean(x), x.mean()) and layout.mean(x).shape == ()
    assert torch.equal(layout.std(x), x.std()) and layout.std(x).shape == ()
    loss = x.mean()  # a loss the module already reduced passes unchanged
    assert torch.equal(layout.mean(loss), loss)


def test_each_replica_reduces_its_own_rows():
    R, B = 3, 16
    x = torch.randn(R * B, 3, 1, dtype=torch.float64)
    layout = ReplicaLayout(R)
    rows = x.numpy().reshape(R, -1)
    np.testing.assert_allclose(layout.mean(x).numpy(), rows.mean(1))
    np.testing.assert_allclose(layout.std(x).numpy(), rows.std(1, ddof=1))
    with pytest.raises(ValueError, match="does not split into 3 replicas"):
        layout.blocks(torch.zeros(7, 2))


def test_one_replica_permutes_as_randperm():
    torch.manual_seed(0)
    chunks = ReplicaLayout(1).minibatches(30, 4, "cpu")
    torch.manual_seed(0)
    expected = torch.randperm(30).chunk(4)
    assert len(chunks) == len(expected) and all(torch.equal(a, b) for a, b in zip(chunks, expected))


def test_each_replica_permutes_its_own_rows():
    R, rows, chunks = 3, 60, 4
    got = ReplicaLayout(R).minibatches(rows, chunks, "cpu")
    per = rows // R
    assert len(got) == chunks
    blocks = torch.cat([c.reshape(R, -1) for c in got], 1)  # [R, per]: each replica's rows, in visit order
    for r in range(R):
        assert torch.equal(blocks[r].sort().values, torch.arange(r * per, (r + 1) * per))
    assert all(c.numel() % R == 0 for c in got)  # every minibatch holds as many rows of every replica


def _grads(R: int, n: int, seed: int = 0) -> list[torch.nn.Parameter]:
    g = torch.Generator().manual_seed(seed)
    params = [torch.nn.Parameter(torch.zeros(R * n, *shape)) for shape in ((4, 3), (4,))]
    for p in params:
        p.grad = torch.randn(p.shape, generator=g) * 5.0
    return params


def test_one_replica_clips_as_clip_grad_norm():
    ours, theirs = _grads(1, 2), _grads(1, 2)
    norm = ReplicaLayout(1).clip_grad_norm_(ours, 1.0)
    expected = torch.nn.utils.clip_grad_norm_(theirs, 1.0)
    assert torch.equal(norm, expected)
    assert all(torch.equal(a.grad, b.grad) for a, b in zip(ours, theirs))


@pytest.mark.parametrize("agents", [None, 2])
def test_replicas_clip_each_replica_or_agent_alone(agents):
    R, n = 3, 2
    ours, theirs = _grads(R, n), _grads(R, n)
    norm = ReplicaLayout(R).clip_grad_norm_(ours, 1.0, agents=agents)
    groups = R * (agents or 1)
    expected = clip_grad_norm_per_replica_(theirs, 1.0, groups)
    assert norm.shape == (groups,) and torch.equal(norm, expected)
    assert all(torch.equal(a.grad, b.grad) for a, b in zip(ours, theirs))
    # each group alone: the torch clip of its own rows
    rows = R * n // groups
    for k in range(groups):
        own = [torch.nn.Parameter(p[k * rows:(k + 1) * rows].detach().clone()) for p in _grads(R, n)]
        for o, p in zip(own, _grads(R, n)):
            o.grad = p.grad[k * rows:(k + 1) * rows].clone()
        torch.testing.assert_close(torch.nn.utils.clip_grad_norm_(own, 1.0), norm[k])
        for o, p in zip(own, ours):
            torch.testing.assert_close(o.grad, p.grad[k * rows:(k + 1) * rows])


def test_parts_are_each_replicas_rows():
    data = TensorDict({"x": torch.arange(12).reshape(6, 2)}, [6, 2])
    assert ReplicaLayout(1).parts(data)[0] is data
    parts = ReplicaLayout(3).parts(data)
    assert [p["x"].tolist() for p in parts] == [[[0, 1], [2, 3]], [[4, 5], [6, 7]], [[8, 9], [10, 11]]]


def _collected(R: int, E: int, T: int) -> TensorDict:
    """A collected batch ``[R*E, T]`` whose entries say whose they are: replica, rollout, step."""
    replica = torch.arange(R).repeat_interleave(E).unsqueeze(1).expand(R * E, T)
    step = torch.arange(T).expand(R * E, T)
    return TensorDict({"replica": replica, "step": step, "rollout": torch.arange(R * E).unsqueeze(1)
                       .expand(R * E, T)}, [R * E, T])


def test_one_replica_stores_and_samples_as_a_plain_buffer():
    layout = ReplicaLayout(1)
    buffer = layout.replay_buffer(buffer_size=100, batch_size=8, device="cpu")
    items = layout.replay_items(_collected(1, 3, 5))
    assert items.shape == (15,)
    buffer.extend(items)
    assert buffer.sample().shape == (8,)
    assert type(buffer.sampler).__name__ == "RandomSampler"


def test_each_replica_stores_in_and_samples_from_its_own_column():
    R, E, T, B = 3, 2, 4, 10
    layout = ReplicaLayout(R)
    buffer = layout.replay_buffer(buffer_size=100, batch_size=B, device="cpu")
    items = layout.replay_items(_collected(R, E, T))
    assert items.shape == (E * T, R)
    assert torch.equal(items["replica"], torch.arange(R).expand(E * T, R))  # column r: replica r's
    buffer.extend(items)
    sample = buffer.sample()
    assert sample.shape == (R * B,)
    assert torch.equal(sample["replica"], torch.arange(R).repeat_interleave(B))  # replica-major


def test_per_replica_items_broadcast_over_blocks():
    stat = torch.tensor([[1.0], [2.0]])  # one stored item's entry, [n, 1]
    assert ReplicaLayout(1).per_replica_item(stat).shape == (1, 1, 2, 1)
    stats = torch.arange(6.0).reshape(3, 2, 1)  # [R, n, 1]
    out = ReplicaLayout(3).per_replica_item(stats)
    assert out.shape == (3, 1, 2, 1) and torch.equal(out[:, 0], stats)
