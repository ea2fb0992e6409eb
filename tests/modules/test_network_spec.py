"""``NetworkSpec``: the builders build the same networks from a spec as from their keywords, and refuse a
setting given twice."""
from __future__ import annotations

import pytest
import torch

from torchrl_damac.algorithms import DamacConfig, MaacConfig, MaddpgConfig, build_algorithm
from torchrl_damac.modules import (NetworkSpec, make_actor, make_attention_critic, make_critic,
                                   make_maddpg_critic)

N, OBS, A = 3, 18, 5
SPEC = dict(num_cells=16, depth=3, share_params=False, device="cpu", compute_dtype=torch.bfloat16, replicas=2)


def _state(module) -> dict:
    return {k: v.clone() for k, v in module.state_dict().items()}


@pytest.mark.parametrize("builder, keywords", [
    (make_actor, SPEC),
    (make_critic, SPEC),
    (make_maddpg_critic, {k: SPEC[k] for k in ("num_cells", "depth", "device", "replicas")}),
    (make_attention_critic, {k: SPEC[k] for k in ("num_cells", "device", "replicas")}),
])
def test_a_spec_builds_the_network_its_keywords_build(builder, keywords):
    torch.manual_seed(0)
    from_keywords = builder(N, OBS, A, **keywords)
    torch.manual_seed(0)
    from_spec = builder(N, OBS, A, spec=NetworkSpec(**SPEC))
    a, b = _state(from_keywords), _state(from_spec)
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    assert repr(from_keywords) == repr(from_spec)


def test_a_setting_given_twice_is_refused_by_name():
    with pytest.raises(TypeError, match=r"make_actor: num_cells=64 given beside spec="):
        make_actor(N, OBS, A, spec=NetworkSpec(num_cells=16), num_cells=64)
    make_actor(N, OBS, A, spec=NetworkSpec(num_cells=16), num_cells=16)  # the same value: no clash
    with pytest.raises(TypeError, match="spec must be a NetworkSpec"):
        make_critic(N, OBS, A, spec={"num_cells": 16})


@pytest.mark.parametrize("config, precision", [(DamacConfig, None), (lambda: DamacConfig(precision="bf16"),
                                                                     torch.bfloat16),
                                               (MaacConfig, None), (MaddpgConfig, None)])
def test_an_algorithm_builds_one_spec_from_its_config(config, precision):
    cfg = config()
    algorithm = build_algorithm(cfg, N, OBS, A, replicas=2)
    assert algorithm.networks == NetworkSpec(num_cells=cfg.hidden, depth=cfg.depth,
                                             share_params=cfg.share_params, device=torch.device("cpu"),
                                             compute_dtype=precision, replicas=2)
