"""``compute_dtype=torch.bfloat16``: the same function to bfloat16's precision, float32 parameters and
gradients (the optimiser's master weights), and a DAMAC update with ``algo.precision=bf16``."""
from __future__ import annotations

import copy

import pytest
import torch

from torchrl_damac.algorithms import build_algorithm
from torchrl_damac.algorithms.damac import DamacConfig
from torchrl_damac.modules import make_actor, make_critic
from torchrl_damac.modules.batched_mlp import BatchedMultiAgentMLP

B, N, O, A = 64, 3, 18, 5


def _bf16_copy(module):
    """The same parameters, computing in bfloat16."""
    other = copy.deepcopy(module)
    for m in other.modules():
        if isinstance(m, BatchedMultiAgentMLP):
            m.compute_dtype = torch.bfloat16
    return other


def test_bf16_critic_matches_fp32_and_keeps_fp32_gradients():
    torch.manual_seed(0)
    critic = make_critic(N, O).module
    fast = _bf16_copy(critic)
    obs, act = torch.randn(B, N, O), torch.randint(A, (B, N))
    ref, out = critic(obs, act), fast(obs, act)
    assert out.dtype == torch.float32 and out.shape == (B, N, A)
    scale = ref.abs().max()
    assert (out - ref).abs().max() <= 2e-2 * scale  # bfloat16 keeps 8 bits of mantissa
    assert not torch.equal(out, ref)  # it did compute in bfloat16
    out.pow(2).mean().backward()
    ref.pow(2).mean().backward()
    for p, q in zip(fast.parameters(), critic.parameters()):
        assert p.dtype == torch.float32 and p.grad.dtype == torch.float32
        # measured: 0.2-5.6% relative error per tensor, the largest on the first layer (its inputs in bfloat16)
        assert (p.grad - q.grad).norm() <= 0.1 * q.grad.norm()


def test_bf16_actor_logits_match_fp32():
    torch.manual_seed(0)
    actor = make_actor(N, O)
    fast = make_actor(N, O, compute_dtype=torch.bfloat16)
    fast.load_state_dict(actor.state_dict())
    from tensordict import TensorDict

    td = TensorDict({"agents": TensorDict({"observation": torch.randn(B, N, O)}, [B, N])}, [B])
    ref = actor(td.clone())["agents", "logits"]
    out = fast(td.clone())["agents", "logits"]
    assert out.dtype == torch.float32
    assert (out - ref).abs().max() <= 2e-2 * ref.abs().max()


def test_compute_dtype_and_precision_are_checked():
    with pytest.raises(ValueError, match="compute_dtype must be None, torch.float32 or torch.bfloat16"):
        make_critic(N, O, compute_dtype=torch.float16)
    with pytest.raises(ValueError, match=r"algo.precision='fp16' is not allowed: fp32 or bf16"):
        DamacConfig(precision="fp16").validate()


def test_a_bf16_damac_update_moves_the_fp32_parameters():
    from tensordict import TensorDict

    torch.manual_seed(0)
    algo = build_algorithm(DamacConfig(precision="bf16"), N, O, A)
    g = torch.Generator().manual_seed(1)
    agents = lambda **kw: TensorDict({"observation": torch.randn(B, N, O, generator=g),  # noqa: E731
                                      "lambda": torch.rand(B, N, 1, generator=g), **kw}, [B, N])
    batch = TensorDict({"agents": agents(action=torch.randint(A, (B, N), generator=g)),
                        "next": TensorDict({"agents": agents(reward=torch.randn(B, N, 1, generator=g)),
                                            "done": torch.zeros(B, 1, dtype=torch.bool),
                                            "terminated": torch.zeros(B, 1, dtype=torch.bool)}, [B])}, [B])
    before = [p.detach().clone() for p in algo.loss.parameters()]
    out = algo.update(batch)
    assert torch.isfinite(out["loss_qvalue"]) and torch.isfinite(out["loss_actor"])
    params = list(algo.loss.parameters())
    assert all(p.dtype == torch.float32 for p in params)
    assert sum(not torch.equal(b, p) for b, p in zip(before, params)) >= len(params) // 2
