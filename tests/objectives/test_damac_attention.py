"""DAMACLoss on MAAC's attention critic (the MAAC configuration of the baselines)."""
from __future__ import annotations

import torch
from damac_toys import transitions
from torchrl.objectives import SoftUpdate

from torchrl_damac.modules import make_actor, make_attention_critic
from torchrl_damac.objectives import DAMACLoss

N, O, A, H, HEADS = 4, 6, 5, 16, 4


def test_damac_loss_on_the_attention_critic_is_maac_shaped():
    """MAAC = DAMACLoss(actor, attention critic, beta=0, entropy_coeff=1/reward_scale): it runs, and each
    loss reaches only its own network."""
    torch.manual_seed(4)
    B = 16
    loss = DAMACLoss(make_actor(N, O, num_cells=H), make_attention_critic(N, O, num_cells=H, heads=HEADS),
                     beta=0.0, entropy_coeff=0.01)
    loss.make_value_estimator(gamma=0.99)
    SoftUpdate(loss, tau=1e-3)
    g = torch.Generator().manual_seed(0)
    batch = transitions(torch.randn(B, N, O, generator=g), torch.randint(A, (B, N), generator=g),
                        torch.randn(B, N, O, generator=g), torch.randn(B, N, 1, generator=g),
                        torch.zeros(B, 1, dtype=torch.bool))
    out = loss(batch)
    actor_p = list(loss.actor_network_params.values(True, True))
    critic_p = list(loss.qvalue_network_params.values(True, True))
    a = torch.autograd.grad(out["loss_actor"], actor_p + critic_p, allow_unused=True, retain_graph=True)
    c = torch.autograd.grad(out["loss_qvalue"], actor_p + critic_p, allow_unused=True)
    assert all(g is not None for g in a[:len(actor_p)]) and all(g is None for g in a[len(actor_p):])
    assert all(g is None for g in c[:len(actor_p)]) and all(g is not None for g in c[len(actor_p):])
