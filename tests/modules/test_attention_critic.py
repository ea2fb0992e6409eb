"""MAAC's attention critic against a plain per-agent, per-pair re-computation, its symmetry and its
contract (DAMACLoss on top of it: tests/objectives/test_damac_attention.py)."""
from __future__ import annotations

import copy
import math

import pytest
import torch

from torchrl_damac.modules import AttentionCritic
from torchrl_damac.modules import attention_critic as attention_module

N, OBS_DIM, A, H, HEADS = 4, 6, 5, 16, 4


def inputs(B=7, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.randn(B, N, OBS_DIM, generator=g), torch.randint(A, (B, N), generator=g)


def plain_attention_critic(critic: AttentionCritic, obs, act, state_action=None):
    """MAAC's critic written out agent by agent and pair by pair with python loops and ``@``; with
    ``state_action`` ``[B, N, OBS_DIM + A]`` that is the encoders' input instead of
    ``[obs | one_hot(act)]``."""
    leaky = torch.nn.functional.leaky_relu
    B = obs.shape[0]
    d = H // HEADS
    if state_action is None:
        state_action = torch.cat((obs, torch.nn.functional.one_hot(act, A).float()), -1)
    enc = [leaky(state_action[:, j] @ critic.state_action_encoder.weight[j]
                 + critic.state_action_encoder.bias[j]) for j in range(N)]
    own = [leaky(obs[:, i] @ critic.state_encoder.weight[i] + critic.state_encoder.bias[i]) for i in range(N)]
    values = torch.zeros(B, N, A)
    logits = torch.zeros(B, N, HEADS, N)
    for i in range(N):
        heads_out = []
        for h in range(HEADS):
            rows = slice(h * d, (h + 1) * d)
            q = own[i] @ critic.query.weight[rows].T  # [B, d]
            others = [j for j in range(N) if j != i]
            k = torch.stack([enc[j] @ critic.key.weight[rows].T for j in others], 1)  # [B, n-1, d]
            v = torch.stack([leaky(enc[j] @ critic.value.weight[rows].T + critic.value.bias[rows])
                             for j in others], 1)
            lg = (k @ q.unsqueeze(-1)).squeeze(-1) / math.sqrt(d)  # [B, n-1]
            for col, j in enumerate(others):
                logits[:, i, h, j] = lg[:, col]
            heads_out.append((torch.softmax(lg, -1).unsqueeze(-1) * v).sum(1))
        x = torch.cat([own[i], *heads_out], -1)
        hidden = leaky(x @ critic.head_hidden.weight[i] + critic.head_hidden.bias[i])
        values[:, i] = hidden @ critic.head_out.weight[i] + critic.head_out.bias[i]
    return values, logits


@pytest.fixture(params=["broadcast", "bmm"])
def attention_path(request, monkeypatch):
    """Run a test through both of ``_attend``'s computations (broadcast products, batched matrix products)."""
    if request.param == "bmm":
        monkeypatch.setattr(attention_module, "_BROADCAST_MAX_ELEMENTS", 0)
    return request.param


def test_matches_the_plain_recomputation(attention_path):
    torch.manual_seed(0)
    critic = AttentionCritic(N, OBS_DIM, A, num_cells=H, heads=HEADS)
    obs, act = inputs()
    values, logits = critic(obs, act)
    assert values.shape == (7, N, A) and logits.shape == (7, N, HEADS, N)
    want_values, want_logits = plain_attention_critic(critic, obs, act)
    torch.testing.assert_close(values, want_values, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(logits, want_logits, rtol=1e-5, atol=1e-6)


def test_gradients_match_the_plain_recomputation(attention_path):
    """Every parameter's gradient (the critic's own backward, layout-keeping products included) equals
    autograd's through the plain loops, for a loss on both the values and the logits."""
    torch.manual_seed(6)
    critic = AttentionCritic(N, OBS_DIM, A, num_cells=H, heads=HEADS)
    obs, act = inputs(B=11, seed=2)
    g = torch.Generator().manual_seed(7)
    w_values, w_logits = torch.randn(11, N, A, generator=g), torch.randn(11, N, HEADS, N, generator=g)

    def grads(values, logits):
        loss = (values * w_values).sum() + (logits * w_logits).sum()
        return torch.autograd.grad(loss, list(critic.parameters()))

    got = grads(*critic(obs, act))
    want = grads(*plain_attention_critic(critic, obs, act))
    for (name, _), a, b in zip(critic.named_parameters(), got, want):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-5, msg=lambda m, name=name: f"{name}: {m}")


@pytest.mark.parametrize("a_transposed", [False, True])
@pytest.mark.parametrize("b_transposed", [False, True])
@pytest.mark.parametrize("bias_shape", [None, (3, 4, 1), (3, 1, 6), (3, 4, 6)])
def test_layout_keeping_product_has_bmm_gradients(a_transposed, b_transposed, bias_shape):
    """``_baddbmm``: torch's ``baddbmm`` forward and gradients (gradcheck in float64), with each operand's
    gradient laid out like the operand."""
    def operand(rows, cols, transposed):
        if transposed:
            return torch.randn(3, cols, rows, dtype=torch.float64).transpose(1, 2).requires_grad_()
        return torch.randn(3, rows, cols, dtype=torch.float64, requires_grad=True)

    torch.manual_seed(8)
    a, b = operand(4, 5, a_transposed), operand(5, 6, b_transposed)
    bias = None if bias_shape is None else torch.randn(*bias_shape, dtype=torch.float64, requires_grad=True)
    product = attention_module._baddbmm
    assert torch.autograd.gradcheck(product, (bias, a, b))
    out = product(bias, a, b)
    want = torch.bmm(a, b) if bias is None else torch.baddbmm(bias, a, b)
    torch.testing.assert_close(out, want)
    grad_a, grad_b = torch.autograd.grad(out, (a, b), torch.randn_like(out))
    assert grad_a.stride() == a.stride() and grad_b.stride() == b.stride()


def test_own_action_is_not_an_input():
    torch.manual_seed(1)
    critic = AttentionCritic(N, OBS_DIM, A, num_cells=H, heads=HEADS)
    obs, act = inputs()
    values, _ = critic(obs, act)
    for i in range(N):
        changed = act.clone()
        changed[:, i] = (changed[:, i] + 1) % A
        other_values, _ = critic(obs, changed)
        torch.testing.assert_close(other_values[:, i], values[:, i])  # row i ignores u_i
        assert not torch.allclose(other_values[:, (i + 1) % N], values[:, (i + 1) % N])  # the others see it


def _permuted(critic: AttentionCritic, perm: torch.Tensor) -> AttentionCritic:
    """The same critic with its per-agent parameter sets reordered: new agent k is old agent perm[k]."""
    twin = copy.deepcopy(critic)
    with torch.no_grad():
        for layer in (twin.state_action_encoder, twin.state_encoder, twin.head_hidden, twin.head_out):
            layer.weight.copy_(layer.weight[perm])
            layer.bias.copy_(layer.bias[perm])
    return twin


@pytest.mark.parametrize("perm", [[0, 2, 3, 1], [3, 1, 2, 0], [1, 0, 3, 2]])
def test_equivariant_to_permuting_agents(perm, attention_path):
    """Relabelling agents (inputs with their parameter sets) relabels the outputs; in particular an
    agent's values do not depend on the order of the others."""
    torch.manual_seed(2)
    critic = AttentionCritic(N, OBS_DIM, A, num_cells=H, heads=HEADS)
    obs, act = inputs()
    perm = torch.tensor(perm)
    values, logits = critic(obs, act)
    p_values, p_logits = _permuted(critic, perm)(obs[:, perm], act[:, perm])
    torch.testing.assert_close(p_values, values[:, perm], rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(p_logits, logits[:, perm][..., perm], rtol=1e-5, atol=1e-6)


def test_input_norm_is_batchnorm_in_train_mode(attention_path):
    torch.manual_seed(3)
    critic = AttentionCritic(N, OBS_DIM, A, num_cells=H, heads=HEADS, input_norm=True)
    obs, act = inputs(B=64)
    values, _ = critic(obs, act)
    bn = torch.nn.BatchNorm1d(N * OBS_DIM, affine=False).train()
    sa = torch.cat((obs, torch.nn.functional.one_hot(act, A).float()), -1)
    bn_sa = torch.nn.BatchNorm1d(N * (OBS_DIM + A), affine=False).train()
    normed_sa = bn_sa(sa.reshape(64, -1)).reshape(64, N, OBS_DIM + A)
    normed_obs = bn(obs.reshape(64, -1)).reshape(64, N, OBS_DIM)
    want, _ = plain_attention_critic(critic, normed_obs, act, state_action=normed_sa)
    torch.testing.assert_close(values, want, rtol=1e-4, atol=1e-5)


def test_replicas_are_independent_critics(attention_path):
    """A critic with R = 2 replicas computes, on each replica-major half of the batch, what a single
    critic holding that replica's parameters computes (BatchNorm statistics per replica included)."""
    torch.manual_seed(4)
    R, n = 2, N
    twin = AttentionCritic(n, OBS_DIM, A, num_cells=H, heads=HEADS, input_norm=True, replicas=R)
    obs, act = inputs(B=2 * 9, seed=5)
    values, logits = twin(obs, act)
    for r in range(R):
        single = AttentionCritic(n, OBS_DIM, A, num_cells=H, heads=HEADS, input_norm=True)
        with torch.no_grad():
            for name in ("state_action_encoder", "state_encoder", "head_hidden", "head_out"):
                for p in ("weight", "bias"):
                    getattr(getattr(single, name), p).copy_(
                        getattr(getattr(twin, name), p)[r * n:(r + 1) * n])
            for name in ("query", "key", "value"):
                rows = slice(r * H, (r + 1) * H)
                getattr(single, name).weight.copy_(getattr(twin, name).weight[rows])
                if getattr(single, name).bias is not None:
                    getattr(single, name).bias.copy_(getattr(twin, name).bias[rows])
        half = slice(r * 9, (r + 1) * 9)
        want_values, want_logits = single(obs[half], act[half])
        torch.testing.assert_close(values[half], want_values, rtol=1e-5, atol=1e-6)
        torch.testing.assert_close(logits[half], want_logits, rtol=1e-5, atol=1e-6)


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="n_agents must be >= 2"):
        AttentionCritic(1, OBS_DIM)
    with pytest.raises(ValueError, match="num_cells=10 must be divisible by heads=4"):
        AttentionCritic(N, OBS_DIM, num_cells=10)
    critic = AttentionCritic(N, OBS_DIM, A, num_cells=H, heads=HEADS)
    with pytest.raises(ValueError, match=r"action must have shape \[7, 4\]"):
        critic(torch.randn(7, N, OBS_DIM), torch.zeros(7, N - 1, dtype=torch.long))
