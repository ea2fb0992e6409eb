"""MAAC's reward normalisation as a TorchRL replay-buffer transform.

MAAC (``algo.normalise_rewards``) learns from every replay sample with agent i's reward standardised by
the replay buffer's statistics of agent i's rewards::

    r_i  ->  (r_i - mean_i) / std_i,   mean_i, std_i over every r_i the buffer holds

(``numpy.std``, ddof 0; a std below 1e-8 counts as 1e-8). The buffer itself keeps the raw rewards.
:class:`ReplayRewardNormalisation` does it through TorchRL's replay-buffer transform API
(``buffer.append_transform``): ``ReplayBuffer.extend`` calls the transform's ``inv`` before it writes,
which drops the cached statistics and passes the data through unchanged; ``ReplayBuffer.sample`` (and
``buffer[index]``) call its forward on the items just read from the storage (a gathered copy), which gets a
new, normalised reward tensor. Read the raw stored rewards from ``buffer.storage``.
"""
from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.envs import Transform

from ..replica_layout import ReplicaLayout

__all__ = ["ReplayRewardNormalisation", "reward_statistics"]

#: the smallest std a reward is divided by (MAAC's guard against a constant reward)
STD_FLOOR = 1e-8


def reward_statistics(storage, reward_key: NestedKey) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean and std (ddof 0, floored at 1e-8) over the first dimension of every ``reward_key`` entry the
    replay ``storage`` holds: each of one stored item's shape, ``[n, 1]`` (``[R, n, 1]`` for a storage of
    R replica columns, each column's own).

    Computed from the storage itself, so it is exact whatever the buffer has overwritten: a
    ``LazyTensorStorage`` fills slots ``0..len-1`` in order and then wraps, so its first ``len(storage)``
    slots are exactly what it holds (read as views, no copy)."""
    rewards = storage[: len(storage)].get(reward_key)  # [N, n, 1] or [N, R, n, 1]
    return rewards.mean(0), rewards.std(0, correction=0).clamp_min(STD_FLOOR)


class ReplayRewardNormalisation(Transform):
    """Standardise the rewards of every replay sample by the buffer's per-agent statistics (MAAC).

    Args:
        storage: the replay buffer's storage, read (never written) for :func:`reward_statistics`.
        reward_key: where transitions hold ``r_t``, e.g. ``("next", "agents", "reward")`` ``[*B, n, 1]``.
        layout: the replicas of the samples: with R replicas a sample ``[R*B]`` is replica-major and
            replica r's rows are standardised by replica r's storage column.

    Append it to the buffer that owns ``storage``: ``buffer.append_transform(transform)``. Its statistics
    are cached from the first sample after each ``extend`` until the next.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(8), batch_size=4)
        >>> _ = buffer.append_transform(ReplayRewardNormalisation(buffer.storage, "reward", ReplicaLayout(1)))
        >>> _ = buffer.extend(TensorDict({"reward": torch.tensor([[1.0], [3.0]])}, [2]))
        >>> buffer.storage[:2]["reward"].flatten().tolist()  # the storage keeps raw rewards
        [1.0, 3.0]
        >>> sorted(buffer[:2]["reward"].flatten().tolist())  # what a sample reads: (r - 2) / 1
        [-1.0, 1.0]
    """

    def __init__(self, storage, reward_key: NestedKey, layout: ReplicaLayout):
        super().__init__(in_keys=[reward_key], out_keys=[reward_key])
        self.storage = storage
        self.reward_key = reward_key
        self.layout = layout
        self._statistics = None

    def statistics(self) -> tuple[torch.Tensor, torch.Tensor]:
        """The cached :func:`reward_statistics` of the storage (``[n, 1]`` each; ``[R, n, 1]`` for R
        replicas)."""
        if self._statistics is None:
            self._statistics = reward_statistics(self.storage, self.reward_key)
        return self._statistics

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Replace the rewards read from the buffer by ``(r - mean) / std`` of their replica's column (a new
        tensor: what the storage holds is never written).

        A sample is flat and replica-major, ``[R*B]``; ``buffer[index]`` reads items as they are stored
        (``[N, R]`` or, one replica, ``[N]``; one item ``[R]`` or ``[]``), where the statistics broadcast as
        they are."""
        reward = tensordict.get(self.reward_key)  # [R*B, n, 1] (or [N, R, n, 1], ...)
        mean, std = self.statistics()  # [n, 1] or [R, n, 1]
        if tensordict.batch_dims == 1:  # replica-major rows: each replica's block by its own statistics
            blocks = self.layout.blocks(reward)  # [R, B, n, 1]
            normalised = (blocks - self.layout.per_replica_item(mean)) / self.layout.per_replica_item(std)
        else:
            normalised = (reward - mean) / std
        return tensordict.set(self.reward_key, normalised.reshape(reward.shape))

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        """On ``extend``: the storage is about to change, so the statistics are dropped; the data is written
        unchanged (raw rewards)."""
        self._statistics = None
        return tensordict
