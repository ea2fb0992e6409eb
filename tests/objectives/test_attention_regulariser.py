"""MAAC's attention regulariser in DAMACLoss against a plain re-computation from the critic's parameters.

MAAC (Iqbal and Sha 2019, its reference critic) adds to its critic loss, for every agent i,
``1e-3 * sum_heads mean_{batch, j != i} (q_i . k_j)^2``: the squares of the *raw* dot products of agent i's
query with the other agents' keys, taken before the softmax's ``1/sqrt(d)`` scaling. Here that sum is
written out agent by agent, head by head and pair by pair from the critic's parameters (not from the
critic's returned logits, which are the scaled ones) and compared with what ``attention_reg_coeff`` adds
to ``loss_qvalue``, in value and in gradient, through both of the critic's attention paths.
"""
from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F
from damac_toys import transitions
from torchrl.objectives import SoftUpdate

from torchrl_damac.modules import attention_critic as attention_module
from torchrl_damac.modules import make_actor, make_attention_critic
from torchrl_damac.objectives import DAMACLoss

N, OBS_DIM, A, H, HEADS = 4, 6, 5, 16, 4  # head dimension d = H / HEADS = 4
B = 16
COEFF = 0.5  # large, so that float32 rounding of the TD term stays out of the comparison


def plain_raw_logit_regulariser(params: dict, obs: torch.Tensor, act: torch.Tensor, input_norm: bool):
    """``sum_i sum_heads mean_{b, j != i} (q_i . k_j)^2`` with python loops over agents, heads and pairs.

    Args:
        params: the critic's parameters by key (``("module", layer, "weight" | "bias")``).
        obs: observations ``[B, n, o]``; act: actions int64 ``[B, n]``.
        input_norm: standardise each encoder input feature over the batch, as BatchNorm1d(affine=False)
            in train mode (biased variance, eps 1e-5).

    Returns:
        The regulariser, a 0-d tensor (without the coefficient).
    """
    p = lambda *key: params[("module", *key)]  # noqa: E731
    leaky = F.leaky_relu
    state_action = torch.cat((obs, F.one_hot(act, A).float()), -1)  # [B, n, o + A]
    state = obs
    if input_norm:
        norm = lambda x: (x - x.mean(0)) / torch.sqrt(x.var(0, unbiased=False) + 1e-5)  # noqa: E731
        state_action, state = norm(state_action), norm(state)
    d = H // HEADS
    encoded = [leaky(state_action[:, j] @ p("state_action_encoder", "weight")[j]
                     + p("state_action_encoder", "bias")[j]) for j in range(N)]  # e_j, [B, H]
    own = [leaky(state[:, i] @ p("state_encoder", "weight")[i] + p("state_encoder", "bias")[i])
           for i in range(N)]  # s_i, [B, H]
    total = torch.zeros(())
    for i in range(N):
        for h in range(HEADS):
            rows = slice(h * d, (h + 1) * d)
            query = own[i] @ p("query", "weight")[rows].T  # q_i of head h, [B, d]
            raw = []
            for j in range(N):
                if j == i:  # an agent does not attend to itself
                    continue
                key = encoded[j] @ p("key", "weight")[rows].T  # k_j of head h, [B, d]
                raw.append((query * key).sum(-1))  # q_i . k_j, unscaled, [B]
            total = total + torch.stack(raw, -1).pow(2).mean()  # mean over (batch, j != i)
    return total


@pytest.fixture(params=["broadcast", "bmm"])
def attention_path(request, monkeypatch):
    """Both of the critic's attention computations (broadcast products, batched matrix products)."""
    if request.param == "bmm":
        monkeypatch.setattr(attention_module, "_BROADCAST_MAX_ELEMENTS", 0)
    assert attention_module._attends_by_broadcast(1, N, H, B) == (request.param == "broadcast")
    return request.param


@pytest.mark.parametrize("input_norm", [False, True])
def test_attention_regulariser_squares_the_raw_logits_as_maac(attention_path, input_norm):
    torch.manual_seed(3)
    critic = make_attention_critic(N, OBS_DIM, A, num_cells=H, heads=HEADS, input_norm=input_norm)
    loss = DAMACLoss(make_actor(N, OBS_DIM, A, num_cells=H), critic, beta=0.0, attention_reg_coeff=COEFF)
    loss.make_value_estimator(gamma=0.99)
    SoftUpdate(loss, tau=1e-3)
    g = torch.Generator().manual_seed(0)
    obs, act = torch.randn(B, N, OBS_DIM, generator=g), torch.randint(A, (B, N), generator=g)
    batch = transitions(obs, act, torch.randn(B, N, OBS_DIM, generator=g), torch.randn(B, N, 1, generator=g),
                        torch.zeros(B, 1, dtype=torch.bool))
    params = dict(loss.qvalue_network_params.items(True, True))
    leaves = list(params.values())

    def critic_loss(coeff):
        loss.attention_reg_coeff = coeff
        torch.manual_seed(9)  # the target's sampled next actions: the same in both calls
        value, _ = loss.qvalue_loss(batch.clone())
        return value, torch.autograd.grad(value, leaves)

    with_reg, grads_with = critic_loss(COEFF)
    without, grads_without = critic_loss(0.0)
    want = COEFF * plain_raw_logit_regulariser(params, obs, act, input_norm)
    # the values' and the output head's parameters do not reach the regulariser: gradient 0
    want_grads = [torch.zeros_like(leaf) if grad is None else grad
                  for leaf, grad in zip(leaves, torch.autograd.grad(want, leaves, allow_unused=True))]
    added = with_reg - without
    assert want > 1e-3  # the regulariser is not negligible here
    ratio = f"added / plain = {float(added.detach() / want):.4f} (1/d = {HEADS / H})"
    torch.testing.assert_close(added, want.detach(), rtol=1e-4, atol=1e-6, msg=lambda m: f"{m}\n{ratio}")
    for (name, _), a, b, w in zip(params.items(), grads_with, grads_without, want_grads):
        torch.testing.assert_close(a - b, w, rtol=1e-3, atol=1e-5, msg=lambda m, name=name: f"{name}: {m}")
