"""The update's diagnostics in train.csv mean what they say: recomputed here from the networks alone."""
from __future__ import annotations

import copy
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "train"))
from test_update_order import tiny_trainer  # noqa: E402


def test_q_mean_and_entropy_are_those_of_the_networks_before_the_step(tmp_path):
    trainer = tiny_trainer(tmp_path)
    torch.manual_seed(3)
    sample = trainer.buffer.sample()
    loss = trainer.loss
    with torch.no_grad():
        critic_in = sample.select(("agents", "observation"), ("agents", "action")).clone()
        with loss.qvalue_network_params.to_module(loss.qvalue_network):
            q_all = loss.qvalue_network(critic_in)["agents", "action_value"]  # [B, n, A]
        q_taken = q_all.gather(-1, sample["agents", "action"].unsqueeze(-1))  # Q_i(o, u) at the buffer's u
        with loss.actor_network_params.to_module(loss.actor_network):
            logits = loss.actor_network.module[0](
                sample.select(("agents", "observation")))["agents", "logits"]
        log_pi = logits.log_softmax(-1)
        entropy = -(log_pi.exp() * log_pi).sum(-1)
    out = copy.deepcopy(trainer.algorithm).update(sample)
    torch.testing.assert_close(out["q_mean"], q_taken.mean())
    torch.testing.assert_close(out["entropy"], entropy.mean())
    assert set(out) >= {"td_error", "target_mean", "advantage_abs", "advantage_std"}
    assert "advantage" not in out  # its mean is ~0 by construction: the scale is what is logged
    assert out["advantage_abs"] > 0 and out["advantage_std"] > 0
    # |Q - y| averaged, and Q - y averaged, tie target_mean to q_mean: mean(y) = mean(Q) - mean(Q - y)
    assert abs(float(out["q_mean"] - out["target_mean"])) <= float(out["td_error"]) + 1e-6
