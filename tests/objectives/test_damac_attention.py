"""DAMACLoss on MAAC's attention critic (the MAAC configuration of the baselines)."""
from __future__ import annotations

import torch
from damac_toys import transitions
from torchrl.objectives import SoftUpdate

from torchrl_damac.modules import make_actor, make_attention_critic
from torchrl_damac.objectives import DAMACLoss

N, OBS_DIM, A, H, HEADS = 4, 6, 5, 16, 4


def test_damac_loss_on_the_attention_critic_is_maac_shaped():
    """MAAC = DAMACLoss(actor, attention critic, beta=0, entropy_coeff=1/reward_scale): it runs, and each
    loss reaches only its own network."""
    torch.manual_seed(4)
    B = 16
    loss = DAMACLoss(make_actor(N, OBS_DIM, num_cells=H),
                     make_attention_critic(N, OBS_DIM, num_cells=H, heads=HEADS),
                     beta=0.0, entropy_coeff=0.01)
    loss.make_value_estimator(gamma=0.99)
    SoftUpdate(loss, tau=1e-3)
    g = torch.Generator().manual_seed(0)
    batch = transitions(torch.randn(B, N, OBS_DIM, generator=g), torch.randint(A, (B, N), generator=g),
                        torch.randn(B, N, OBS_DIM, generator=g), torch.randn(B, N, 1, generator=g),
                        torch.zeros(B, 1, dtype=torch.bool))
    out = loss(batch)
    actor_p = list(loss.actor_network_params.values(True, True))
    critic_p = list(loss.qvalue_network_params.values(True, True))
    a = torch.autograd.grad(out["loss_actor"], actor_p + critic_p, allow_unused=True, retain_graph=True)
    c = torch.autograd.grad(out["loss_qvalue"], actor_p + critic_p, allow_unused=True)
    assert all(g is not None for g in a[:len(actor_p)]) and all(g is None for g in a[len(actor_p):])
    assert all(g is None for g in c[:len(actor_p)]) and all(g is not None for g in c[len(actor_p):])


def _batch(B=16, seed=0):
    g = torch.Generator().manual_seed(seed)
    return transitions(torch.randn(B, N, OBS_DIM, generator=g), torch.randint(A, (B, N), generator=g),
                       torch.randn(B, N, OBS_DIM, generator=g), torch.randn(B, N, 1, generator=g),
                       torch.zeros(B, 1, dtype=torch.bool))


def _losses(**kw):
    torch.manual_seed(5)
    actor, critic = (make_actor(N, OBS_DIM, num_cells=H),
                     make_attention_critic(N, OBS_DIM, num_cells=H, heads=HEADS))
    loss = DAMACLoss(actor, critic, beta=0.0, **kw)
    loss.make_value_estimator(gamma=0.99)
    SoftUpdate(loss, tau=1e-3)
    return loss


def test_maac_regularisers_add_what_maac_adds():
    """attention: c * sum_{i, heads} mean_{batch, j != i} of the raw (q . k)^2, logit / scale, in the critic
    loss (tests/objectives/test_attention_regulariser.py rebuilds q . k from the parameters); policy:
    c * mean(raw logits^2) in the actor loss (here averaged over agents as the actor loss is). MAAC's
    c is 1e-3; a large c keeps float32 rounding of the losses out of the comparison."""
    batch = _batch()
    plain, regularised = _losses(), _losses(attention_reg_coeff=0.5, logits_reg_coeff=0.5)
    regularised.load_state_dict(plain.state_dict())
    outs = []
    for loss in (plain, regularised):
        torch.manual_seed(9)
        outs.append(loss(batch.clone()))
    with torch.no_grad():
        # [B, n, heads, n]
        critic_logits = regularised.qvalue_network(batch.clone())["agents", "attention_logits"]
        off_diagonal = critic_logits[..., ~torch.eye(N, dtype=torch.bool).unsqueeze(-2).expand(N, HEADS, N)]
        want_attention = 0.0
        for i in range(N):
            for h in range(HEADS):
                others = [j for j in range(N) if j != i]
                raw_logit = (critic_logits[:, i, h, others]
                             / regularised.qvalue_network.module.attention_logit_scale)
                want_attention += raw_logit.pow(2).mean()
        raw = regularised.actor_network.module[0](batch.clone())["agents", "logits"]  # [B, n, A]
    assert off_diagonal.abs().sum() > 0
    torch.testing.assert_close(outs[1]["loss_qvalue"] - outs[0]["loss_qvalue"], 0.5 * want_attention,
                               rtol=1e-4, atol=1e-7)
    torch.testing.assert_close(outs[1]["loss_actor"] - outs[0]["loss_actor"], 0.5 * raw.pow(2).mean(),
                               rtol=1e-4, atol=1e-7)


def test_attention_regulariser_needs_an_attention_critic():
    from torchrl_damac.modules import make_critic

    loss = DAMACLoss(make_actor(N, OBS_DIM, num_cells=H), make_critic(N, OBS_DIM, num_cells=H), beta=0.0,
                     attention_reg_coeff=1e-3)
    loss.make_value_estimator(gamma=0.99)
    SoftUpdate(loss, tau=1e-3)
    import pytest

    with pytest.raises(KeyError, match="make_attention_critic"):
        loss(_batch())
