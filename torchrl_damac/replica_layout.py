"""The replica-major layout of R independent copies of one run trained side by side (``replicas=R``).

Every batch of R replicas is *replica-major*: of its ``M`` rows along the first dimension, rows
``[r*M/R, (r+1)*M/R)`` are replica r's (a collected batch ``[R*E, T]``, a replay sample ``[R*B]``); every
replicated parameter holds the replicas' blocks along its first dimension the same way (``[R*n, ...]``
in the batched MLPs, replica r's agent i in row ``r*n + i``). The replay storage holds items ``[R]``:
replica r's transitions in column r.

:class:`ReplicaLayout` is every operation that depends on that layout, so that the algorithms and the
training loop never ask how many replicas there are: per-replica means of losses and diagnostics,
per-replica gradient clipping, per-replica minibatch permutations, the replicas' parts of a batch, the
replay buffer and what it stores, the replicas' seeds. ``ReplicaLayout(1)`` is a single run and computes
exactly what a run without replicas computes (the same ops, the same random draws), so a one-replica run
is bit for bit the plain one.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable

import torch
from tensordict import TensorDictBase
from torchrl.data import LazyTensorStorage, RandomSampler, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import Sampler

__all__ = ["ReplicaLayout", "ReplicaSampler", "build_replica_buffer", "clip_grad_norm_per_replica_",
           "split_replicas"]


def split_replicas(x: torch.Tensor, replicas: int) -> torch.Tensor:
    """``x`` ``[M, ...]`` as ``[R, M/R, ...]`` (its R replica-major blocks), or a ``ValueError`` if R
    does not divide M."""
    if x.shape[0] % replicas:
        raise ValueError(f"a batch of {x.shape[0]} rows does not split into {replicas} replicas: the batch "
                         "must hold the same number of rows for every replica, replica-major")
    return x.reshape(replicas, x.shape[0] // replicas, *x.shape[1:])


def clip_grad_norm_per_replica_(params, max_norm: float, replicas: int) -> torch.Tensor:
    """``torch.nn.utils.clip_grad_norm_`` done separately for each of ``replicas`` independent copies.

    Every parameter of a replicated network holds the replicas replica-major along its first dimension
    (``[R*n, ...]``: replica r's rows ``[r*n, (r+1)*n)``), so ``grad.reshape(R, -1)`` row r is replica r's
    share. Replica r's gradient is scaled by ``min(1, max_norm / (||g_r|| + 1e-6))`` with ``||g_r||`` the
    2-norm over all of *its* parameters' gradients, the clipping a single run of replica r does; one
    norm over all replicas would couple them.

    Returns:
        ``[R]``: each replica's gradient norm before clipping.
    """
    grads = [p.grad for p in params if p.grad is not None]
    if not grads:
        return torch.zeros(replicas)
    for g in grads:
        if g.shape[0] % replicas:
            raise ValueError(f"a gradient of shape {list(g.shape)} has no replica-major first dimension for "
                             f"{replicas} replicas")
    squares = torch.stack([g.reshape(replicas, -1).pow(2).sum(1) for g in grads]).sum(0)  # [R]
    norms = squares.sqrt()
    scale = (max_norm / (norms + 1e-6)).clamp(max=1.0)
    for g in grads:
        # row -> its replica's
        g.mul_(scale.repeat_interleave(g.shape[0] // replicas).view(-1, *([1] * (g.ndim - 1))))
    return norms


class ReplicaSampler(Sampler):
    """Uniform replay with replacement for R replicas stored as ``[capacity, R]``.

    ``sample(storage, R * B)`` returns the index pair ``(slot [R*B], replica [R*B])``, replica-major:
    rows ``[r*B, (r+1)*B)`` are B uniform slots of replica r's column. One ``randint`` of shape
    ``[R, B]`` draws every replica's indices; row r of it is replica r's alone.
    """

    def __init__(self, replicas: int):
        self.replicas = int(replicas)

    def sample(self, storage, batch_size: int) -> tuple[Any, dict]:
        if len(storage) == 0:
            raise RuntimeError("Cannot sample from an empty storage.")
        R = self.replicas
        if batch_size % R:
            raise ValueError(f"a replay sample of {batch_size} does not split into {R} replicas")
        device = getattr(storage, "device", None)
        slot = torch.randint(len(storage), (R, batch_size // R), generator=storage._rng, device=device)
        replica = torch.arange(R, device=device).repeat_interleave(batch_size // R)
        return (slot.reshape(-1), replica), {}

    def _empty(self) -> None:
        pass

    def dumps(self, path) -> None:
        pass

    def loads(self, path) -> None:
        pass

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, state_dict: dict) -> None:
        return


def build_replica_buffer(buffer_size: int, batch_size: int, replicas: int, device) -> TensorDictReplayBuffer:
    """A replay buffer of ``buffer_size`` transitions per replica; ``sample()`` gives ``[R * batch_size]``
    (replica-major). ``extend`` takes ``[N, R]``: N transitions of every replica."""
    return TensorDictReplayBuffer(storage=LazyTensorStorage(buffer_size, device=device),
                                  sampler=ReplicaSampler(replicas), batch_size=replicas * batch_size)


@dataclass(frozen=True)
class ReplicaLayout:
    """R independent replicas side by side, replica-major (see the module docstring).

    Args:
        count: the number of replicas R (1: a single run).

    Examples:
        >>> import torch
        >>> layout = ReplicaLayout(2)
        >>> layout.mean(torch.tensor([1.0, 3.0, 10.0, 30.0]))  # rows 0-1 are replica 0's, 2-3 replica 1's
        tensor([ 2., 20.])
        >>> ReplicaLayout(1).mean(torch.tensor([1.0, 3.0, 10.0, 30.0]))
        tensor(11.)
    """

    count: int = 1

    def __post_init__(self):
        if isinstance(self.count, bool) or not isinstance(self.count, int) or self.count < 1:
            raise ValueError(f"replicas must be an integer >= 1, got {self.count!r}")

    def seeds(self, seed: int) -> list[int]:
        """The replicas' seeds: replica r is the run of seed ``seed + r``."""
        return [seed + r for r in range(self.count)]

    # ------------------------------------------------------------- losses
    @property
    def loss_reduction(self) -> str:
        """The ``reduction`` a loss module is built with: ``"mean"`` for one replica, ``"none"`` (per-sample
        losses ``[R*B]``, averaged per replica by :meth:`mean`) for several."""
        return "mean" if self.count == 1 else "none"

    def mean(self, x: torch.Tensor) -> torch.Tensor:
        """Each replica's mean of a replica-major ``x`` ``[R*B, ...]``: ``[R]``; a single run's ``x.mean()``
        (0-d; a loss built with :attr:`loss_reduction` is already that mean and passes unchanged).

        Summed over replicas, these per-replica mean losses step every replica by the gradient of its own
        mean loss alone."""
        return x.mean() if self.count == 1 else x.reshape(self.count, -1).mean(1)

    def std(self, x: torch.Tensor) -> torch.Tensor:
        """Each replica's standard deviation (Bessel-corrected, as ``torch.std``) of ``x`` ``[R*B, ...]``:
        ``[R]``; a single run's ``x.std()``."""
        return x.std() if self.count == 1 else x.reshape(self.count, -1).std(1)

    def clip_grad_norm_(self, params: Iterable[torch.Tensor], max_norm: float,
                        agents: int | None = None) -> torch.Tensor:
        """Clip the gradients of ``params`` to ``max_norm`` replica by replica (with ``agents=n``, each
        replica's each agent's network alone: parameters ``[R*n, ...]``, replica- then agent-major).

        Returns the norms before clipping: 0-d for one replica (``torch.nn.utils.clip_grad_norm_``), else
        ``[R]``, or ``[R*n]`` with ``agents``."""
        params = list(params)
        if agents is not None:
            return clip_grad_norm_per_replica_(params, max_norm, self.count * agents)
        if self.count == 1:
            return torch.nn.utils.clip_grad_norm_(params, max_norm)
        return clip_grad_norm_per_replica_(params, max_norm, self.count)

    def minibatches(self, rows: int, chunks: int, device) -> list[torch.Tensor]:
        """A random permutation of the ``rows`` rows of a replica-major batch, cut into ``chunks`` minibatches
        of row indices. Every replica permutes its own rows and each minibatch is replica-major, the same
        number of rows of every replica; one replica: ``torch.randperm(rows).chunk(chunks)``."""
        if self.count == 1:
            return list(torch.randperm(rows, device=device).chunk(chunks))
        R, per = self.count, rows // self.count
        own = torch.rand(R, per, device=device).argsort(1)  # row r: a uniform permutation of replica r's rows
        own = own + torch.arange(R, device=device).unsqueeze(1) * per  # as flat row indices, [R, per]
        return [chunk.reshape(-1) for chunk in own.chunk(chunks, dim=1)]

    # ------------------------------------------------------------- batches
    def blocks(self, x: torch.Tensor) -> torch.Tensor:
        """``x`` ``[R*B, ...]`` as ``[R, B, ...]`` (a view where ``x`` allows); ``ValueError`` if R does not
        divide its rows."""
        return split_replicas(x, self.count)

    def parts(self, data: TensorDictBase) -> list[TensorDictBase]:
        """A replica-major batch ``[R*E, ...]`` as each replica's ``[E, ...]`` (views; one replica: the batch
        itself)."""
        if self.count == 1:
            return [data]
        rows = data.shape[0] // self.count
        return [data[r * rows:(r + 1) * rows] for r in range(self.count)]

    # -------------------------------------------------------------- replay
    def replay_buffer(self, buffer_size: int, batch_size: int, device) -> TensorDictReplayBuffer:
        """Uniform replay with replacement (as MAAC samples) of ``buffer_size`` transitions per replica, in
        memory; ``sample()`` gives ``[R * batch_size]``, replica-major, each replica's rows from its own
        transitions (:class:`ReplicaSampler`). One replica: TorchRL's ``RandomSampler`` on items ``[]``."""
        if self.count == 1:
            return TensorDictReplayBuffer(storage=LazyTensorStorage(buffer_size, device=device),
                                          sampler=RandomSampler(), batch_size=batch_size)
        return build_replica_buffer(buffer_size, batch_size, self.count, device)

    def replay_items(self, batch: TensorDictBase) -> TensorDictBase:
        """What :meth:`replay_buffer`'s ``extend`` takes from a collected batch ``[R*E, T]``: its ``E*T``
        transitions of every replica, ``[E*T, R]`` (replica r's in column r); one replica: ``[E*T]``."""
        if self.count == 1:
            return batch.reshape(-1)
        return batch.reshape(self.count, -1).permute(1, 0).contiguous()

    def per_replica_item(self, value: torch.Tensor) -> torch.Tensor:
        """A value shaped like one stored item's entry (``[...]``; ``[R, ...]``, one per replica column, for
        several replicas), e.g. a statistic over the storage's first dimension, as ``[R, 1, ...]``: it
        broadcasts over :meth:`blocks` of a sample ``[R, B, ...]``, each replica's rows against its own."""
        entry = value.shape if self.count == 1 else value.shape[1:]
        return value.reshape(self.count, 1, *entry)
