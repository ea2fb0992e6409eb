"""The decentralised actor and the counterfactual critic against explicit per-agent computations."""
from __future__ import annotations

import doctest

import pytest
import torch
import torch.nn.functional as F
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import MultiAgentMLP

import torchrl_damac.modules.actor as actor_module
import torchrl_damac.modules.critic as critic_module
from torchrl_damac.modules import CounterfactualCritic, counterfactual_inputs, make_actor, make_critic
from torchrl_damac.modules.batched_mlp import BatchedMultiAgentMLP


def agent_td(obs, action=None):
    B, n = obs.shape[:2]
    fields = {"observation": obs} if action is None else {"observation": obs, "action": action}
    return TensorDict({"agents": TensorDict(fields, [B, n])}, [B])


def oracle_mlp(net: MultiAgentMLP, agent: int, x: torch.Tensor) -> torch.Tensor:
    """Agent ``agent``'s MLP applied with F.linear from its own slice of the parameters."""
    weights = [(k, net.params[k]) for k in sorted(net.params.keys(), key=int)]
    h = x
    for idx, (_, layer) in enumerate(weights):
        w, b = layer["weight"], layer["bias"]
        if not net.share_params:
            w, b = w[agent], b[agent]
        h = F.linear(h, w, b)
        if idx < len(weights) - 1:
            h = F.leaky_relu(h, 0.01)
    return h


# ------------------------------------------------------------------------------------------- actor
def test_actor_keys_shapes_and_modes():
    torch.manual_seed(0)
    actor = make_actor(n_agents=3, obs_dim=7)
    td = actor(agent_td(torch.randn(64, 3, 7)))
    logits, action = td["agents", "logits"], td["agents", "action"]
    assert logits.shape == (64, 3, 5) and action.shape == (64, 3) and action.dtype == torch.int64
    assert ((action >= 0) & (action < 5)).all()
    log_prob = torch.log_softmax(logits, -1).gather(-1, action.unsqueeze(-1)).squeeze(-1)
    torch.testing.assert_close(td["agents", "action_log_prob"], log_prob)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        greedy = actor(agent_td(td["agents", "observation"]))["agents", "action"]
    assert torch.equal(greedy, logits.argmax(-1))
    with set_exploration_type(ExplorationType.RANDOM):
        obs = td["agents", "observation"]
        sampled = torch.stack([actor(agent_td(obs))["agents", "action"] for _ in range(5)])
    assert (sampled != greedy).any()  # random mode samples


@pytest.mark.parametrize("share_params", [False, True])
def test_actor_logits_match_per_agent_oracle(share_params):
    torch.manual_seed(1)
    actor = make_actor(n_agents=3, obs_dim=4, share_params=share_params)
    net = actor.module[0].module
    obs = torch.randn(10, 3, 4)
    obs[:, 1] = obs[:, 0]  # agents 0 and 1 see the same observation
    logits = actor(agent_td(obs))["agents", "logits"]
    for i in range(3):
        torch.testing.assert_close(logits[:, i], oracle_mlp(net, i, obs[:, i]))
    same = torch.allclose(logits[:, 0], logits[:, 1])
    assert same == share_params  # per-agent parameters by default


def test_actor_rejects_bad_sizes():
    with pytest.raises(ValueError, match="n_agents.*0"):
        make_actor(0, 4)
    with pytest.raises(ValueError, match="obs_dim"):
        make_actor(2, 2.5)


# ------------------------------------------------------------------------------- batched MLP path
def test_batched_mlp_equals_torchrl_vmap_forward_and_gradients():
    torch.manual_seed(2)
    net = BatchedMultiAgentMLP(6, 4, 3, centralized=False, share_params=False, depth=2, num_cells=16,
                               activation_class=torch.nn.LeakyReLU)
    x = torch.randn(2, 5, 3, 6)
    fast, slow = net(x), MultiAgentMLP.forward(net, x)
    torch.testing.assert_close(fast, slow)
    params = list(net.parameters())
    torch.testing.assert_close(torch.autograd.grad(fast.pow(2).sum(), params),
                               torch.autograd.grad(slow.pow(2).sum(), params))


# ------------------------------------------------------------------------------------------ critic
def test_counterfactual_inputs_handmade():
    """n = 2, o = 1, A = 3: row i = [o_1, o_2, 1h(u_1) or 0, 1h(u_2) or 0]."""
    obs = torch.tensor([[[10.0], [20.0]]])
    action = torch.tensor([[2, 0]])
    x = counterfactual_inputs(obs, action, 3)
    expected = torch.tensor([[[10.0, 20.0, 0, 0, 0, 1, 0, 0],
                              [10.0, 20.0, 0, 0, 1, 0, 0, 0]]])
    assert torch.equal(x, expected)
    with_id = counterfactual_inputs(obs, action, 3, agent_id=True)
    assert torch.equal(with_id[..., -2:], torch.eye(2).unsqueeze(0))


@pytest.mark.parametrize("share_params", [False, True])
def test_critic_matches_per_agent_oracle(share_params):
    """Q[b, i, :] = MLP_i(o_1..o_n, 1h(u_j) for j != i, 0 for j = i (, 1h(i))), built by hand per agent."""
    torch.manual_seed(3)
    n, o, A = 3, 4, 5
    critic = CounterfactualCritic(n, o, A, share_params=share_params, num_cells=32)
    obs, action = torch.randn(6, n, o), torch.randint(A, (6, n))
    q = critic(obs, action)
    assert q.shape == (6, n, A)
    for i in range(n):
        parts = [obs.reshape(6, n * o)]
        for j in range(n):
            parts.append(torch.zeros(6, A) if j == i else F.one_hot(action[:, j], A).float())
        if share_params:
            parts.append(F.one_hot(torch.full((6,), i), n).float())
        torch.testing.assert_close(q[:, i], oracle_mlp(critic.mlp, i, torch.cat(parts, -1)))


def test_factorised_critic_equals_explicit_inputs_and_gradients():
    torch.manual_seed(4)
    critic = CounterfactualCritic(6, 24)
    obs, action = torch.randn(2, 7, 6, 24), torch.randint(5, (2, 7, 6))
    fast = critic(obs, action)
    slow = MultiAgentMLP.forward(critic.mlp, counterfactual_inputs(obs, action, 5))
    torch.testing.assert_close(fast, slow)
    params = list(critic.parameters())
    torch.testing.assert_close(torch.autograd.grad(fast.pow(2).sum(), params),
                               torch.autograd.grad(slow.pow(2).sum(), params))


@pytest.mark.parametrize("share_params", [False, True])
def test_critic_row_does_not_depend_on_own_action(share_params):
    torch.manual_seed(5)
    n = 4
    critic = CounterfactualCritic(n, 3, share_params=share_params)
    obs, action = torch.randn(32, n, 3), torch.randint(5, (32, n))
    q = critic(obs, action)
    for i in range(n):
        changed = action.clone()
        changed[:, i] = (changed[:, i] + torch.randint(1, 5, (32,))) % 5  # a different own action
        q2 = critic(obs, changed)
        torch.testing.assert_close(q2[:, i], q[:, i], rtol=0, atol=0)  # own row: identical
        others = [j for j in range(n) if j != i]
        assert (q2[:, others] - q[:, others]).abs().max() > 1e-4  # the others' rows see u_i


def test_make_critic_module_keys():
    critic = make_critic(2, 3)
    td = critic(agent_td(torch.randn(4, 2, 3), torch.randint(5, (4, 2))))
    assert td["agents", "action_value"].shape == (4, 2, 5)
    assert critic.in_keys == [("agents", "observation"), ("agents", "action")]


def test_critic_rejects_bad_shapes():
    critic = CounterfactualCritic(3, 4)
    with pytest.raises(ValueError, match=r"\[\*B, 3, 4\]"):
        critic(torch.randn(2, 3, 5), torch.zeros(2, 3, dtype=torch.long))
    with pytest.raises(ValueError, match="action must have shape"):
        critic(torch.randn(2, 3, 4), torch.zeros(2, 2, dtype=torch.long))


def test_docstring_examples_run():
    for module in (actor_module, critic_module):
        result = doctest.testmod(module)
        assert result.attempted > 0 and result.failed == 0
