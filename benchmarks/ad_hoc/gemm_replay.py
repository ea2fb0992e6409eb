"""The matrix products of one call of a function, replayed alone: what they cost with everything else free.

``record_products(fn)`` runs ``fn`` once under a dispatch mode and keeps, in order, every op that
``torch.utils.flop_counter`` counts FLOPs for (``mm``, ``addmm``, ``bmm``, ``baddbmm``, ...), each
with its operands' shapes and strides (expanded and transposed operands included) and its scalar
arguments. ``replay(products)`` returns a function that calls those ops again, in the same order, on
fresh operands of the same layout, so its rate is the GEMMs' rate inside the real call with no
elementwise work, no autograd and no Python around them.

Products split in two kinds:

* **layer** products: a network layer's GEMM (``mm``/``addmm``, or a ``bmm``/``baddbmm`` batched over
  at most ``LAYER_MAX_BATCH`` matrices: agents, replicas); any implementation of the same networks
  at the same batch size does these FLOPs;
* **per-sample** products: a ``bmm`` batched over samples (and heads), as attention computes its
  logits and weighted sums; a fused attention kernel would replace these.

Torch and :mod:`benchmarks.timing` only, so that :mod:`benchmarks.maac_reference_harness` can use it on the
reference's code without importing this project.
"""
from __future__ import annotations

import torch
from torch.utils._python_dispatch import TorchDispatchMode
from torch.utils._pytree import tree_map
from torch.utils.flop_counter import flop_registry

from ..timing import per_second

LAYER_MAX_BATCH = 64  # more matrices in one batched product than this: one per sample


class _TensorSpec:
    __slots__ = ("shape", "stride", "dtype")

    def __init__(self, t: torch.Tensor):
        self.shape, self.stride, self.dtype = tuple(t.shape), t.stride(), t.dtype

    def make(self) -> torch.Tensor:
        t = torch.empty_strided(self.shape, self.stride, dtype=self.dtype)
        # fill the storage, not the view: an expanded operand (a zero stride) shares its elements
        torch.as_strided(t, (t.untyped_storage().nbytes() // t.element_size(),), (1,)).normal_()
        return t


class _ProductRecorder(TorchDispatchMode):
    def __init__(self):
        super().__init__()
        self.products: list[tuple] = []  # (func, args with _TensorSpec, kwargs with _TensorSpec)

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        if func._overloadpacket in flop_registry:
            spec = lambda x: _TensorSpec(x) if isinstance(x, torch.Tensor) else x  # noqa: E731
            self.products.append((func, tree_map(spec, args), tree_map(spec, kwargs)))
        return func(*args, **kwargs)


def record_products(fn) -> list[tuple]:
    """The matrix products one call of ``fn()`` dispatches, in order (see the module docstring)."""
    recorder = _ProductRecorder()
    with recorder:
        fn()
    return recorder.products


def is_layer_product(product: tuple) -> bool:
    """Whether a recorded product is a layer's GEMM rather than a per-sample one (module docstring)."""
    func, args, _ = product
    if func._overloadpacket in (torch.ops.aten.bmm, torch.ops.aten.baddbmm):
        batched = args[0] if func._overloadpacket is torch.ops.aten.bmm else args[1]
        return batched.shape[0] <= LAYER_MAX_BATCH
    return True


def product_flops(product: tuple) -> int:
    """FLOPs of one recorded product (``torch.utils.flop_counter``'s formula)."""
    func, args, kwargs = product
    fake = lambda x: torch.empty(x.shape, dtype=x.dtype, device="meta") if isinstance(x, _TensorSpec) else x  # noqa: E731
    meta_args, meta_kwargs = tree_map(fake, args), tree_map(fake, kwargs)
    out = func(*meta_args, **meta_kwargs)
    return flop_registry[func._overloadpacket](*meta_args, **meta_kwargs, out_val=out)


def replay(products: list[tuple]):
    """A function that runs ``products`` once more, in order, on fresh operands of the recorded layouts."""
    make = lambda x: x.make() if isinstance(x, _TensorSpec) else x  # noqa: E731
    calls = [(func, tree_map(make, args), tree_map(make, kwargs)) for func, args, kwargs in products]

    def run() -> None:
        with torch.no_grad():
            for func, args, kwargs in calls:
                func(*args, **kwargs)

    return run


def replay_rate(products: list[tuple], seconds: float, warmup: float = 0.5) -> float:
    """Calls per second of ``replay(products)`` over ``seconds`` (after ``warmup`` seconds untimed), the
    median of :func:`benchmarks.timing.measure`."""
    return per_second(replay(products), seconds, warmup=1, warmup_seconds=warmup)
