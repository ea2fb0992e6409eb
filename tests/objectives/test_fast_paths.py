"""The update's two overhead cuts compute what TorchRL's own code computes: ``ForeachSoftUpdate`` against
``SoftUpdate``, and ``params_in_module`` against ``TensorDict.to_module``."""
from __future__ import annotations

import contextlib

import torch
from torchrl.objectives import SoftUpdate

from torchrl_damac.algorithms import DamacConfig, build_algorithm
from torchrl_damac.objectives.utils import ForeachSoftUpdate, params_in_module


def _loss(seed: int):
    torch.manual_seed(seed)
    return build_algorithm(DamacConfig(), 3, 18, 5).loss


def test_foreach_soft_update_moves_the_targets_as_torchrls_soft_update():
    ours, stock = _loss(0), _loss(0)
    for loss in (ours, stock):  # sources away from the targets, the same way in both
        torch.manual_seed(1)
        with torch.no_grad():
            for p in loss.parameters():
                if p.requires_grad:
                    p.add_(torch.randn_like(p))
    fast, reference = ForeachSoftUpdate(ours, tau=0.01), SoftUpdate(stock, tau=0.01)
    assert isinstance(fast, SoftUpdate)
    for _ in range(5):
        fast.step()
        reference.step()
    for loss in (ours, stock):  # a dtype move after the first step reassigns every parameter's .data
        loss.double()
    for _ in range(3):
        fast.step()
        reference.step()
    state, expected = ours.state_dict(), stock.state_dict()
    targets = [k for k in state if k.startswith("target_")]
    assert targets
    for key in state:
        assert state[key].dtype == expected[key].dtype and torch.equal(state[key], expected[key]), key
    # the sources stayed; the targets moved
    assert not torch.equal(state[targets[0]], _loss(0).state_dict()[targets[0]])


def test_params_in_module_skips_only_the_swap_of_a_modules_own_parameters():
    loss = _loss(0)
    own = params_in_module(loss.qvalue_network_params, loss.qvalue_network, {})
    assert isinstance(own, contextlib.nullcontext)
    with torch.no_grad():
        for p in loss.target_qvalue_network_params.values(True, True):
            p.mul_(0.5)  # targets now differ from the parameters
    obs, action = torch.randn(4, 3, 18), torch.randint(5, (4, 3))
    module = loss.qvalue_network.module
    with params_in_module(loss.target_qvalue_network_params, loss.qvalue_network, {}):
        ours = module(obs, action)
    with loss.target_qvalue_network_params.to_module(loss.qvalue_network):
        expected = module(obs, action)
    assert torch.equal(ours, expected)
    assert not torch.equal(module(obs, action), expected)  # and the module's own parameters are back
