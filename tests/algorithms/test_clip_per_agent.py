"""``algo.clip_per_agent``: each agent's network clipped on its own gradient norm, as maddpg-pytorch and MAAC
clip their policies (MADDPG's and MAAC's default), against one norm over all agents (DAMAC's default)."""
from __future__ import annotations

import math

import pytest
import torch

from torchrl_damac.algorithms import MaacConfig, MaddpgConfig, build_algorithm

N, OBS, A = 3, 18, 5


def _grads_after_step(cfg, network: str, scales, replicas: int = 1):
    """Give agent a's parameters of ``network`` the gradient ``scales[a]`` everywhere, take the clipped step,
    and return each (replica, agent)'s gradient norm after clipping and before: ``[R*n]`` each."""
    algorithm = build_algorithm(cfg, N, OBS, A, **({"replicas": replicas} if replicas > 1 else {}))
    params = list(getattr(algorithm.loss, f"{network}_network_params").values(True, True))
    params = [p for p in params if p.shape[0] == replicas * N]  # the per-agent ones
    weights = torch.tensor(scales, dtype=torch.float32).repeat(replicas)  # [R*n]
    loss = sum((p * weights.view(-1, *[1] * (p.ndim - 1))).sum() for p in params)
    before = torch.sqrt(sum(weights.view(-1, 1).pow(2) * p[0].numel() for p in params)).flatten()  # [R*n]
    name = "actor" if network == "actor" else "critic"
    per_agent = cfg.clip_per_agent and (network == "actor" or algorithm.per_agent_critic)
    max_norm = cfg.max_grad_norm if network == "actor" else algorithm.critic_max_grad_norm
    algorithm._step(name, loss, params, max_norm, per_agent)
    after = torch.sqrt(sum(p.grad.reshape(replicas * N, -1).pow(2).sum(1) for p in params))
    return after, before


@pytest.mark.parametrize("replicas", [1, 2])
@pytest.mark.parametrize("network", ["actor", "qvalue"])
def test_each_agent_is_clipped_on_its_own_norm(network, replicas):
    cfg = MaddpgConfig(hidden=8, max_grad_norm=0.5, clip_per_agent=True)
    after, before = _grads_after_step(cfg, network, [1e-4, 1.0, 10.0], replicas)
    want = torch.minimum(before, torch.full_like(before, 0.5))  # min(||g_a||, c), agent by agent
    torch.testing.assert_close(after, want, rtol=1e-4, atol=1e-9)
    assert after[0] == pytest.approx(float(before[0]), rel=1e-4)  # the small agent is not scaled down


def test_without_it_one_norm_over_all_agents_scales_every_agent_alike():
    cfg = MaddpgConfig(hidden=8, max_grad_norm=0.5, clip_per_agent=False)
    after, before = _grads_after_step(cfg, "actor", [1e-4, 1.0, 10.0])
    scale = 0.5 / math.sqrt(float(before.pow(2).sum()))
    torch.testing.assert_close(after, before * scale, rtol=1e-4, atol=1e-12)


def test_maacs_shared_critic_stays_clipped_as_a_whole():
    algorithm = build_algorithm(MaacConfig(hidden=8, clip_per_agent=True), N, OBS, A)
    assert algorithm.per_agent_critic is False and algorithm._clip_critic_per_agent is False


def test_the_default_is_the_references_and_one_shared_network_is_clipped_whole():
    assert MaddpgConfig().clip_per_agent is True  # maddpg-pytorch's; measured in benchmarks/RESULTS.md
    assert MaacConfig().clip_per_agent is True  # MAAC's reference clips each policy alone too
    per_agent = build_algorithm(MaddpgConfig(hidden=8), N, OBS, A)
    assert per_agent._clip_actor_per_agent and per_agent._clip_critic_per_agent
    shared = build_algorithm(MaddpgConfig(hidden=8, share_params=True), N, OBS, A)  # no per-agent rows
    assert not shared._clip_actor_per_agent and not shared._clip_critic_per_agent
