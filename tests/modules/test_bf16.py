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

B, N, OBS_DIM, A = 64, 3, 18, 5


def _bf16_copy(module):
    """The same parameters, computing in bfloat16."""
    other = copy.deepcopy(module)
    for m in other.modules():
        if isinstance(m, BatchedMultiAgentMLP):
            m.compute_dtype = torch.bfloat16
    return other


def test_bf16_critic_matches_fp32_and_keeps_fp32_gradients():
    torch.manual_seed(0)
    critic = make_critic(N, OBS_DIM).module
    fast = _bf16_copy(critic)
    obs, act = torch.randn(B, N, OBS_DIM), torch.randint(A, (B, N))
    ref, out = critic(obs, act), fast(obs, act)
    assert out.dtype == torch.float32 and out.shape == (B, N, A)
    scale = ref.abs().max()
    assert (out - ref).abs().max() <= 2e-2 * scale  # bfloat16 keeps 8 bits of mantissa
    assert not torch.equal(out, ref)  # it did compute in bfloat16
    out.pow(2).mean().backward()
    ref.pow(2).mean().backward()
    for p, q in zip(fast.parameters(), critic.parameters()):
        assert p.dtype == torch.float32 and p.grad.dtype == torch.float32
        # measured: 0.2-5.6% relative error per tensor, the largest on the first layer (its inputs in
        # bfloat16)
        assert (p.grad - q.grad).norm() <= 0.1 * q.grad.norm()


def test_bf16_actor_logits_match_fp32():
    torch.manual_seed(0)
    actor = make_actor(N, OBS_DIM)
    fast = make_actor(N, OBS_DIM, compute_dtype=torch.bfloat16)
    fast.load_state_dict(actor.state_dict())
    from tensordict import TensorDict

    td = TensorDict({"agents": TensorDict({"observation": torch.randn(B, N, OBS_DIM)}, [B, N])}, [B])
    ref = actor(td.clone())["agents", "logits"]
    out = fast(td.clone())["agents", "logits"]
    assert out.dtype == torch.float32
    assert (out - ref).abs().max() <= 2e-2 * ref.abs().max()


def test_compute_dtype_and_precision_are_checked():
    with pytest.raises(ValueError, match="compute_dtype must be None, torch.float32 or torch.bfloat16"):
        make_critic(N, OBS_DIM, compute_dtype=torch.float16)
    with pytest.raises(ValueError, match=r"algo.precision='fp16' is not allowed: fp32 or bf16"):
        DamacConfig(precision="fp16").validate()


def test_a_bf16_damac_update_moves_the_fp32_parameters():
    from tensordict import TensorDict

    torch.manual_seed(0)
    algo = build_algorithm(DamacConfig(precision="bf16"), N, OBS_DIM, A)
    g = torch.Generator().manual_seed(1)
    agents = lambda **kw: TensorDict({"observation": torch.randn(B, N, OBS_DIM, generator=g),  # noqa: E731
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


# --- bfloat16 GEMMs through float32 (torchrl_damac/modules/bf16_gemm.py) ---------------------------------

def _bf16(*shape, seed):
    g = torch.Generator().manual_seed(seed)
    return torch.randn(*shape, generator=g).bfloat16()


def _ulps_apart(x, y):
    """How many bfloat16 steps apart two bfloat16 tensors are, elementwise (same-sign values)."""
    return (x.view(torch.int16).int() - y.view(torch.int16).int()).abs()


@pytest.mark.parametrize("op", ["bmm", "baddbmm", "baddbmm_", "matmul", "mm", "addmm", "linear", "@"])
def test_gemms_through_float32_give_torch_s_own_bf16_gemm(op):
    """The peer is torch's own bfloat16 kernel (float32 accumulation, one rounding): outside the mode
    it computes the same GEMM natively; inside, it is upcast. They may differ only by the summation
    order's last bit, and for the GEMMs that add a third operand (``baddbmm``, ``addmm``, ``linear``) by
    one more step: torch's CPU kernel rounds the product to bfloat16 before adding, the upcast GEMM rounds
    once at the end (as a GPU GEMM with a bias epilogue does)."""
    from torchrl_damac.modules.bf16_gemm import Bf16GemmsViaFloat32

    a3, b3, c3 = _bf16(3, 64, 256, seed=0), _bf16(3, 256, 96, seed=1), _bf16(3, 64, 96, seed=2)
    a2, b2, c2 = a3[0], b3[0], c3[0]
    calls = {
        "bmm": lambda: torch.bmm(a3, b3), "baddbmm": lambda: torch.baddbmm(c3, a3, b3),
        "baddbmm_": lambda: c3.clone().baddbmm_(a3, b3), "matmul": lambda: torch.matmul(a3, b3),
        "mm": lambda: torch.mm(a2, b2), "addmm": lambda: torch.addmm(c2, a2, b2),
        "linear": lambda: torch.nn.functional.linear(a2, b2.t(), c2[0]), "@": lambda: a3 @ b3,
    }
    native = calls[op]()
    with Bf16GemmsViaFloat32():
        upcast = calls[op]()
    assert upcast.dtype == native.dtype == torch.bfloat16 and upcast.shape == native.shape
    apart = _ulps_apart(upcast, native)
    assert apart.max() <= (2 if op in ("baddbmm", "baddbmm_", "addmm", "linear") else 1)
    assert (apart == 0).float().mean() > 0.99


def test_the_upcast_bmm_backward_has_bf16_gradients_like_the_native_one():
    from torchrl_damac.modules.bf16_gemm import Bf16GemmsViaFloat32

    a, b, grad = _bf16(3, 64, 256, seed=0), _bf16(3, 256, 96, seed=1), _bf16(3, 64, 96, seed=2)
    grads = []
    for mode in (None, Bf16GemmsViaFloat32()):
        x, y = a.clone().requires_grad_(), b.clone().requires_grad_()
        if mode is None:
            out = torch.bmm(x, y)
        else:
            with mode:
                out = torch.bmm(x, y)
        out.backward(grad)
        grads.append((x.grad, y.grad))
    for native, upcast in zip(*grads):
        assert upcast.dtype == torch.bfloat16
        assert _ulps_apart(upcast, native).max() <= 1


def test_the_mode_leaves_float32_and_other_ops_alone():
    from torchrl_damac.modules.bf16_gemm import Bf16GemmsViaFloat32

    a, b = torch.randn(3, 8, 16), torch.randn(3, 16, 4)
    with Bf16GemmsViaFloat32():
        out = torch.bmm(a, b)
        mixed = torch.bmm(a, b).bfloat16().exp()
    assert torch.equal(out, torch.bmm(a, b))
    assert torch.equal(mixed, torch.bmm(a, b).bfloat16().exp())


def test_the_bf16_critic_uses_the_upcast_gemms_only_where_the_cpu_lacks_bf16_gemms(monkeypatch):
    """On this CPU the bf16 critic's output is bfloat16's arithmetic either way: the upcast GEMMs and
    torch's native (slow) bf16 GEMMs agree far more closely than either agrees with float32 (measured:
    mean absolute differences 6e-7 and 4e-4)."""
    import contextlib

    from torchrl_damac.modules import bf16_gemm, critic as critic_module

    assert bf16_gemm.bf16_gemms(torch.float32, "cpu").__class__ is contextlib.nullcontext
    assert bf16_gemm.bf16_gemms(torch.bfloat16, "cuda").__class__ is contextlib.nullcontext
    if bf16_gemm.cpu_has_bf16_gemm():
        assert bf16_gemm.bf16_gemms(torch.bfloat16, "cpu").__class__ is contextlib.nullcontext
        pytest.skip("this CPU has bfloat16 GEMMs: the upcast path is off")
    assert isinstance(bf16_gemm.bf16_gemms(torch.bfloat16, "cpu"), bf16_gemm.Bf16GemmsViaFloat32)
    torch.manual_seed(0)
    critic = make_critic(N, OBS_DIM).module
    fast = _bf16_copy(critic)
    obs, act = torch.randn(B, N, OBS_DIM), torch.randint(A, (B, N))
    contexts = []

    def recording(dtype, device):
        contexts.append(bf16_gemm.bf16_gemms(dtype, device))
        return contexts[-1]

    monkeypatch.setattr(critic_module, "bf16_gemms", recording)
    ref, upcast = critic(obs, act), fast(obs, act)
    assert [type(c) for c in contexts] == [contextlib.nullcontext, bf16_gemm.Bf16GemmsViaFloat32]
    monkeypatch.setattr(critic_module, "bf16_gemms", lambda *a: contextlib.nullcontext())
    native = fast(obs, act)
    assert (upcast - native).abs().mean() * 100 < (native - ref).abs().mean()
