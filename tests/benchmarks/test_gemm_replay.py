""":mod:`benchmarks.ad_hoc.gemm_replay`: which products it records, how it classifies them, and that its
replay runs the same products on operands of the recorded layouts."""
import math

import torch

from benchmarks.ad_hoc import gemm_replay


def _work():
    """A layer (addmm), a shared weight broadcast over 3 agents (bmm, stride-0 batch), elementwise work
    (not recorded) and a per-sample attention-like product (bmm over 100 samples)."""
    x, w, b = torch.randn(32, 8), torch.randn(8, 4), torch.randn(4)
    h = torch.addmm(b, x, w).relu()
    shared = torch.randn(5, 4).expand(3, 5, 4)
    y = torch.bmm(shared, torch.randn(3, 4, 6).transpose(1, 2).contiguous().transpose(1, 2))
    q = torch.randn(100, 3, 2)
    return h, y, torch.bmm(q, q.transpose(1, 2)).softmax(-1)


def test_records_products_only_and_splits_layers_from_per_sample():
    products = gemm_replay.record_products(_work)
    names = [str(func) for func, _, _ in products]
    assert names == ["aten.addmm.default", "aten.bmm.default", "aten.bmm.default"]
    assert [gemm_replay.is_layer_product(p) for p in products] == [True, True, False]
    assert [gemm_replay.product_flops(p) for p in products] == [2 * 32 * 8 * 4, 2 * 3 * 5 * 4 * 6,
                                                                 2 * 100 * 3 * 2 * 3]


def test_replay_keeps_layouts_and_runs():
    products = gemm_replay.record_products(_work)
    _, args, _ = products[1]
    shared, right = args
    assert shared.stride[0] == 0 and right.stride == (24, 1, 4)  # the expanded weight, the transposed operand
    seen = []

    class Spy(gemm_replay._ProductRecorder):
        def __torch_dispatch__(self, func, types, args=(), kwargs=None):
            seen.append((str(func), [tuple(a.stride()) for a in args if isinstance(a, torch.Tensor)]))
            return func(*args, **(kwargs or {}))

    run = gemm_replay.replay(products)
    with Spy():
        run()
    assert [name for name, _ in seen] == ["aten.addmm.default", "aten.bmm.default", "aten.bmm.default"]
    assert seen[1][1] == [shared.stride, right.stride]
    rate = gemm_replay.replay_rate(products, seconds=0.05, warmup=0.01)
    assert math.isfinite(rate) and rate > 0
