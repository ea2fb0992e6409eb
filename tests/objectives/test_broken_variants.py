"""The loss tests catch broken losses: each deliberately broken variant below (a one-line mutation of
the library, applied with monkeypatch) must make an oracle test of tests/objectives, tests/modules or
tests/algorithms fail. A test that passed on a broken loss would check nothing."""
from __future__ import annotations

import sys
import types
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "modules"))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "algorithms"))
import test_attention_critic  # noqa: E402
import test_coma  # noqa: E402
import test_damac  # noqa: E402
import test_maddpg  # noqa: E402
import test_mappo  # noqa: E402

import torchrl_damac.modules.attention_critic as attention_module  # noqa: E402
import torchrl_damac.objectives.coma as coma_module  # noqa: E402
import torchrl_damac.objectives.damac as damac_module  # noqa: E402
import torchrl_damac.objectives.maddpg as maddpg_module  # noqa: E402
from torchrl_damac.objectives import utils as utils_module  # noqa: E402


def _td0_ignoring_termination(loss, reward, done, terminated, next_value):
    return utils_module.td0_target(loss, reward, done, torch.zeros_like(terminated), next_value)


def _flags_truncation_terminates(tensordict, keys, name):
    reward, done, _ = utils_module.reward_and_flags(tensordict, keys, name)
    return reward, done, done  # pymarl's mistake: the time limit treated as a terminal state


def _td_lambda_across_episodes(gamma, lmbda, next_value, reward, done, terminated, **kw):
    from torchrl.objectives.value.functional import td_lambda_return_estimate

    return td_lambda_return_estimate(gamma, lmbda, next_value, reward, torch.zeros_like(done), terminated,
                                     **kw)


def _greedy_instead_of_sampled(probs):
    return probs.argmax(-1)


def _others_take_action_zero(logits):
    return torch.nn.functional.one_hot(torch.zeros_like(logits.argmax(-1)), logits.shape[-1]).to(logits.dtype)


def _soft_instead_of_straight_through(logits, tau=1.0, hard=True):
    return torch.softmax(logits / tau, -1)


MUTANTS = {
    # name: (what is patched, replacement, the oracle test that must fail)
    "damac: a terminal state bootstraps": (
        (damac_module, "td0_target", _td0_ignoring_termination),
        lambda mp: test_damac.test_critic_target_exact_over_own_action("next")),
    "damac: actor takes the greedy, not sampled, actions": (
        (damac_module, "sample_categorical", _greedy_instead_of_sampled),
        lambda mp: test_damac.test_actor_gradient_matches_analytic_policy_gradient(0.0, 0.0, 0.0)),
    "maddpg: target policies' actions replaced": (
        (maddpg_module, "_greedy_one_hot", _others_take_action_zero),
        lambda mp: test_maddpg.test_critic_target_uses_the_target_policies_greedy_actions()),
    "maddpg: others' current greedy actions replaced": (
        (maddpg_module, "_greedy_one_hot", _others_take_action_zero),
        lambda mp: test_maddpg.test_actor_step_uses_own_sample_and_the_others_current_greedy_actions(mp)),
    "maddpg: a soft sample, not straight-through one-hot": (
        (maddpg_module, "straight_through_gumbel", _soft_instead_of_straight_through),
        lambda mp: test_maddpg.test_actor_step_uses_own_sample_and_the_others_current_greedy_actions(mp)),
    "attention (broadcast products): logits not scaled by 1/sqrt(d)": (
        (attention_module, "math", types.SimpleNamespace(sqrt=lambda x: 1.0)),
        lambda mp: test_attention_critic.test_matches_the_plain_recomputation("broadcast")),
    "attention (batched matrix products): logits not scaled by 1/sqrt(d)": (
        (attention_module, "math", types.SimpleNamespace(sqrt=lambda x: 1.0)),
        lambda mp: (mp.setattr(attention_module, "_BROADCAST_MAX_ELEMENTS", 0),
                    test_attention_critic.test_matches_the_plain_recomputation("bmm"))),
    "coma: truncation treated as termination": (
        (coma_module, "reward_and_flags", _flags_truncation_terminates),
        lambda mp: test_coma.test_td_lambda_target_matches_backward_loop()),
    "coma: lambda recursion runs across episode ends": (
        (coma_module, "td_lambda_return_estimate", _td_lambda_across_episodes),
        lambda mp: test_coma.test_td_lambda_target_matches_backward_loop()),
    "coma: Q_i read off a wrong entry in the advantage": (
        (coma_module.COMALoss, "_at", lambda values, action: values.gather(-1, action.long().unsqueeze(-1))
         + (values.sum(-1, keepdim=True) * 0.1 if values.shape[-1] > 1 else 0)),
        lambda mp: test_coma.test_counterfactual_advantage_and_actor_loss()),
}


@pytest.mark.parametrize("name", list(MUTANTS))
def test_broken_variant_is_caught(monkeypatch, name):
    (target, attribute, replacement), oracle = MUTANTS[name]
    if isinstance(target, type):
        replacement = staticmethod(replacement)
    monkeypatch.setattr(target, attribute, replacement)
    with pytest.raises(AssertionError):
        oracle(monkeypatch)


def test_mappo_gae_oracle_catches_a_wrong_lambda(monkeypatch):
    """MAPPO's advantage oracle fails when TorchRL's GAE runs with another lambda than the hand loop's."""
    original = test_mappo.Mappo.__init__

    def wrong_lambda(self, cfg, *args, **kw):
        original(self, cfg, *args, **kw)
        self.loss.make_value_estimator(gamma=cfg.gamma, lmbda=1.0)

    monkeypatch.setattr(test_mappo.Mappo, "__init__", wrong_lambda)
    with pytest.raises(AssertionError):
        test_mappo.test_mappo_advantages_are_gae_by_hand()
