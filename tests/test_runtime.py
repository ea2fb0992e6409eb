"""torchrl_damac.runtime: the CPU settings the Trainer applies."""
import resource
import sys

import pytest
import torch

from torchrl_damac.runtime import keep_freed_memory, tune_cpu_runtime


def _minor_faults_of_reallocating(numel: int, blocks: int, repeats: int) -> int:
    """Minor page faults of ``repeats`` rounds of allocating and touching ``blocks`` float tensors of
    ``numel`` elements, then freeing them all (an update's activations, in miniature)."""

    def one_round():
        tensors = [torch.empty(numel).fill_(1.0) for _ in range(blocks)]
        del tensors

    for _ in range(3):  # warm: the first rounds fault their pages in under any setting
        one_round()
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(repeats):
        one_round()
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc mallopt is Linux-only")
def test_keep_freed_memory_stops_page_faults_of_reused_blocks():
    assert keep_freed_memory() is True
    numel = 3 * 2**20 // 4  # 3 MB, one [6, 128, 1024] float32 activation
    pages = 3 * 2**20 // 4096  # 768 pages per block
    # glibc's defaults here: 9000 to 60000 faults (each block unmapped on free, or the freed top of the
    # heap trimmed, then faulted in again); with the blocks kept: 0 to 2 blocks' pages, as the heap settles
    faults = _minor_faults_of_reallocating(numel, blocks=4, repeats=20)
    assert faults < 4 * pages, f"{faults} minor faults for 20 rounds of re-allocating four 3 MB blocks"


def test_tune_cpu_runtime_reports_what_it_applied():
    applied = tune_cpu_runtime(flush_denormal=True, keep_memory=False)
    assert applied == {"flush_denormal": True, "keep_freed_memory": False}
    assert torch.tensor(1e-40, dtype=torch.float32).item() == 0.0  # denormals flush to zero
