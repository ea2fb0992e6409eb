"""DAMACLoss learns on a one-step game where the answer is known, and lambda alone can teach it."""
from __future__ import annotations

import pytest
import torch
from damac_toys import transitions
from torchrl.objectives import SoftUpdate

from torchrl_damac.modules import make_actor, make_critic
from torchrl_damac.objectives import DAMACLoss

pytestmark = pytest.mark.slow  # a few thousand gradient steps per test (9 s each)

N_AGENTS, OBS_DIM, N_ACTIONS, BATCH = 2, 4, 5, 256
GOOD = torch.tensor([3, 1])  # each agent's best action


def train(beta: float, reward_on: bool, updates: int = 80, seed: int = 0) -> torch.Tensor:
    """Train on one-step episodes (terminated) with uniform behaviour actions; return pi_i(GOOD_i | o)."""
    torch.manual_seed(seed)
    actor = make_actor(N_AGENTS, OBS_DIM, num_cells=32)
    loss = DAMACLoss(actor, make_critic(N_AGENTS, OBS_DIM, num_cells=32), beta=beta)
    loss.make_value_estimator(gamma=0.99)
    updater = SoftUpdate(loss, tau=0.05)
    optim = torch.optim.Adam(loss.parameters(), lr=3e-3)
    obs = torch.ones(BATCH, N_AGENTS, OBS_DIM)
    for _ in range(updates):
        action = torch.randint(N_ACTIONS, (BATCH, N_AGENTS))
        good = (action == GOOD).unsqueeze(-1).float()  # [B, n, 1]
        reward = good if reward_on else torch.zeros_like(good)
        # the utility of the state the action led to: high after the good action
        lam_next = 0.1 + 0.9 * good
        terminated = torch.ones(BATCH, 1, dtype=torch.bool)
        batch = transitions(obs, action, obs, reward, terminated, lambda_next=lam_next)
        out = loss(batch)
        optim.zero_grad()
        (out["loss_actor"] + out["loss_qvalue"]).backward()
        optim.step()
        updater.step()
    with torch.no_grad(), loss.actor_network_params.to_module(actor, preserve_module_state=False):
        probs = actor.get_dist(batch[:1]).probs  # pi_i(. | o), [1, n, A]
    return probs[0, torch.arange(N_AGENTS), GOOD]


@pytest.mark.parametrize("beta, reward_on", [(0.0, True), (1.0, False)])
def test_policy_finds_the_good_actions(beta, reward_on):
    """From the reward alone (beta = 0) or from lambda alone (beta = 1, zero reward):
    pi(good) > 0.9 (uniform: 0.2)."""
    assert (train(beta, reward_on) > 0.9).all()


def test_without_reward_and_beta_zero_nothing_is_learned():
    assert (train(0.0, reward_on=False) < 0.4).all()
