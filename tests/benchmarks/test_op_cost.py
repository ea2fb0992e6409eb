"""The FLOP and memory-traffic accounting of :mod:`benchmarks.update_throughput` against hand counts."""
import pytest
import torch

from benchmarks import update_throughput


def _cost(fn):
    counter = update_throughput.OpCost()
    with counter:
        fn()
    return counter.ops


def test_matmul_flops_and_bytes():
    a, b = torch.randn(8, 16), torch.randn(16, 4)
    (flops, moved), = _cost(lambda: torch.mm(a, b))
    assert flops == 2 * 8 * 16 * 4
    assert moved == 4 * (8 * 16 + 16 * 4 + 8 * 4)  # both inputs read, the result written


def test_views_move_nothing_and_in_place_reads_and_writes():
    x, y = torch.randn(100, 10), torch.randn(100, 10)
    ops = _cost(lambda: (x.t(), x.detach(), x.add_(y)))
    assert [moved for _, moved in ops] == [0, 0, 4 * 1000 * 3]  # add_: reads x and y, writes x
    assert all(flops == 0 for flops, _ in ops)


def test_an_expanded_operand_is_read_once():
    x, bias = torch.randn(6, 128, 32), torch.randn(6, 128, 1)
    (_, moved), = _cost(lambda: x.add_(bias))
    assert moved == 4 * (2 * x.numel() + bias.numel())


def test_roofline_takes_the_slower_resource_per_op():
    counter = update_throughput.OpCost()
    counter.ops = [(100, 10), (0, 50)]  # a compute-bound op, then a memory-bound one
    floors = counter.floors(ceiling=10.0, bandwidth=10.0)
    assert floors == pytest.approx({"flop": 10.0, "traffic": 6.0, "roofline": 10.0 + 5.0})
