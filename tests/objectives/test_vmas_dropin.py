"""Drop-in check: every loss trains on an environment we did not write, VMAS's ``navigation`` through
TorchRL's ``VmasEnv``, with TorchRL's ``Collector`` and a ``TensorDictReplayBuffer(LazyTensorStorage)``.

No transform, no postproc, no wrapper of ours: the networks are sized from the env's specs, the
collected batches go into the buffer as they come, and ``loss.set_keys(...)`` with keys read from the
env is the only adaptation. VMAS's layout (checked in :func:`test_vmas_key_layout`) is the one our
losses default to: group ``"agents"``, categorical int64 actions ``[B, n]``, rewards ``[B, n, 1]`` and
``done``/``terminated`` ``[B, 1]`` at the root. VMAS reports its ``max_steps`` horizon as
``terminated`` (there is no ``truncated``), so on VMAS the losses do not bootstrap at the time limit.
"""
from __future__ import annotations

import pytest

pytest.importorskip("vmas")

import torch  # noqa: E402
from tensordict.utils import unravel_key  # noqa: E402
from torchrl.collectors import Collector  # noqa: E402
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer  # noqa: E402
from torchrl.data.replay_buffers import SamplerWithoutReplacement  # noqa: E402
from torchrl.envs import EnvBase  # noqa: E402
from torchrl.envs.libs.vmas import VmasEnv  # noqa: E402
from torchrl.objectives import HardUpdate, SoftUpdate  # noqa: E402
from torchrl.objectives.multiagent import MAPPOLoss  # noqa: E402

from torchrl_damac.algorithms import make_centralised_value  # noqa: E402
from torchrl_damac.modules import make_actor, make_attention_critic, make_critic, make_maddpg_critic  # noqa: E402
from torchrl_damac.objectives import COMALoss, DAMACLoss, MADDPGLoss  # noqa: E402

N_AGENTS, NUM_ENVS, MAX_STEPS = 2, 4, 20
FRAMES = NUM_ENVS * MAX_STEPS  # one batch [4 envs, 20 steps]: one episode per env
BATCHES, STEPS_PER_BATCH, BATCH_SIZE = 2, 3, 32
HIDDEN = 16  # tiny networks: the point is the plumbing, not learning


def make_vmas(seed: int = 0) -> VmasEnv:
    return VmasEnv("navigation", continuous_actions=False, num_envs=NUM_ENVS, n_agents=N_AGENTS,
                   max_steps=MAX_STEPS, seed=seed)


def env_layout(env: EnvBase) -> dict:
    """Everything the networks and ``set_keys`` need, read from the env's specs."""
    (action_key,), (reward_key,) = env.action_keys, env.reward_keys
    group = action_key[0]
    action_spec = env.full_action_spec_unbatched[action_key]
    return {
        "group": group,
        "n_agents": len(env.group_map[group]),
        "obs_dim": env.full_observation_spec_unbatched[group, "observation"].shape[-1],
        "n_actions": action_spec.space.n,
        "action": action_key,
        "reward": reward_key,
        "done": next(k for k in env.done_keys if k == "done"),  # root [B, 1]
        "terminated": next(k for k in env.done_keys if k == "terminated"),
    }


def collector_for(env: EnvBase, policy) -> Collector:
    torch.manual_seed(0)
    return Collector(env, policy, frames_per_batch=FRAMES, total_frames=BATCHES * FRAMES,
                     auto_register_policy_transforms=False)


def snapshot(params) -> dict:
    """Detached copies of a module's parameters or of a loss's ``TensorDictParams``."""
    items = params.named_parameters() if isinstance(params, torch.nn.Module) else params.items(True, True)
    return {name: p.detach().clone() for name, p in items}


def assert_all_changed(before: dict, params, what: str) -> None:
    after = snapshot(params)
    assert after.keys() == before.keys()
    unchanged = [name for name in before if torch.equal(before[name], after[name])]
    assert not unchanged, f"{what}: these parameters did not move: {unchanged}"


def assert_batch_as_collected(batch, env: EnvBase, keys: list) -> None:
    """The collector's raw output [E, T] holds every key the loss reads: nothing was added on our side."""
    assert type(env) is VmasEnv  # not a TransformedEnv
    assert batch.batch_size == (NUM_ENVS, FRAMES // NUM_ENVS)
    present = set(batch.keys(True, True))
    missing = [k for k in map(unravel_key, keys) if k not in present]
    assert not missing, f"the collected batch lacks {missing}"


def adam(params, lr=1e-3):
    return torch.optim.Adam(list(params.values(True, True)) if hasattr(params, "values") else list(params),
                            lr=lr)


def test_vmas_key_layout():
    """The layout the losses rely on (and what set_keys would have to remap if it differed)."""
    env = make_vmas()
    layout = env_layout(env)
    assert env.group_map == {"agents": ["agent_0", "agent_1"]}
    assert env.categorical_actions
    assert layout["action"] == ("agents", "action") and layout["reward"] == ("agents", "reward")
    assert env.full_action_spec["agents", "action"].shape == (NUM_ENVS, N_AGENTS)
    assert env.full_action_spec["agents", "action"].dtype == torch.int64
    assert layout["n_actions"] == 9  # VMAS: 3 choices per axis, combined (not MPE's 5)
    assert env.full_observation_spec["agents", "observation"].shape == (NUM_ENVS, N_AGENTS, 18)
    assert env.full_reward_spec["agents", "reward"].shape == (NUM_ENVS, N_AGENTS, 1)
    assert sorted(env.done_keys) == ["done", "terminated"]  # at the root, no "truncated"
    assert env.full_done_spec["terminated"].shape == (NUM_ENVS, 1)
    env.close()


def off_policy_parts(loss, actor):
    """SoftUpdate, one Adam per term, and snapshots of every parameter set the loss should move."""
    updater = SoftUpdate(loss, tau=0.05)
    optimisers = {"qvalue_loss": adam(loss.qvalue_network_params),
                  "actor_loss": adam(loss.actor_network_params)}
    before = {name: snapshot(getattr(loss, name)) for name in (
        "actor_network_params", "qvalue_network_params", "target_actor_network_params",
        "target_qvalue_network_params")}
    return updater, optimisers, before, snapshot(actor)


def off_policy_steps(buffer, loss, optimisers, updater) -> None:
    """STEPS_PER_BATCH updates in Algorithm 1's order (critic, then actor), each term finite, then
    SoftUpdate."""
    for _ in range(STEPS_PER_BATCH):
        sample = buffer.sample()
        for term, optimiser in optimisers.items():
            optimiser.zero_grad()
            value = getattr(loss, term)(sample)[0]
            assert torch.isfinite(value), f"{term} = {value}"
            value.backward()
            optimiser.step()
        updater.step()


@pytest.mark.parametrize("critic_kind", ["mlp", "attention"])
def test_damac_on_vmas(critic_kind):
    """DAMACLoss (beta = 0: VMAS has no lambda) with make_critic (DAMAC) or make_attention_critic (MAAC)."""
    env = make_vmas()
    L = env_layout(env)
    net = dict(num_cells=HIDDEN, group=L["group"])
    actor = make_actor(L["n_agents"], L["obs_dim"], L["n_actions"], depth=1, **net)
    if critic_kind == "mlp":
        critic = make_critic(L["n_agents"], L["obs_dim"], L["n_actions"], depth=1, **net)
        options = {}
    else:
        critic = make_attention_critic(L["n_agents"], L["obs_dim"], L["n_actions"], heads=2, input_norm=True,
                                       **net)
        options = dict(entropy_coeff=0.01, attention_reg_coeff=1e-3, logits_reg_coeff=1e-3)
    loss = DAMACLoss(actor, critic, beta=0.0, **options)
    loss.set_keys(action=L["action"], reward=L["reward"], done=L["done"], terminated=L["terminated"],
                  action_value=(L["group"], "action_value"), logits=(L["group"], "logits"))
    loss.make_value_estimator(gamma=0.99)
    updater, optimisers, before, before_policy = off_policy_parts(loss, actor)

    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(1_000), batch_size=BATCH_SIZE)
    collector = collector_for(env, actor)
    for batch in collector:
        # every key but lambda (beta = 0: the loss does not read it)
        needed = [k for k in loss.in_keys if k != unravel_key(("next", loss.tensor_keys.domain_utility))]
        assert_batch_as_collected(batch, env, needed)
        buffer.extend(batch.reshape(-1))
        off_policy_steps(buffer, loss, optimisers, updater)
    collector.shutdown()

    out = loss(buffer.sample())
    assert all(torch.isfinite(out[k]) for k in loss.out_keys)
    assert out["lambda_term"] == 0
    # VMAS's root terminated [B, 1] reaches the agents: at its horizon the target is the reward alone
    stored = buffer[:]
    terminated = stored["next", "terminated"].squeeze(-1)  # [B]
    assert terminated.sum() == BATCHES * NUM_ENVS  # one episode end per env and batch
    target = loss.qvalue_loss(stored)[1]["target"]  # [B, n, 1]
    torch.testing.assert_close(target[terminated], stored[("next", *L["reward"])][terminated])
    assert not torch.allclose(target[~terminated], stored[("next", *L["reward"])][~terminated])
    for name, values in before.items():
        assert_all_changed(values, getattr(loss, name), name)
    # the loss trains what the collector runs
    assert_all_changed(before_policy, actor, "the collector's policy")


def test_maddpg_on_vmas():
    """MADDPGLoss on the logits module of make_actor (the collector runs the whole actor) and
    make_maddpg_critic."""
    env = make_vmas()
    L = env_layout(env)
    net = dict(num_cells=HIDDEN, depth=1, group=L["group"])
    actor = make_actor(L["n_agents"], L["obs_dim"], L["n_actions"], **net)
    critic = make_maddpg_critic(L["n_agents"], L["obs_dim"], L["n_actions"], **net)
    loss = MADDPGLoss(actor.module[0], critic)
    loss.set_keys(action=L["action"], reward=L["reward"], done=L["done"], terminated=L["terminated"],
                  logits=(L["group"], "logits"))
    loss.make_value_estimator(gamma=0.95)
    updater, optimisers, before, before_policy = off_policy_parts(loss, actor)

    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(1_000), batch_size=BATCH_SIZE)
    collector = collector_for(env, actor)
    for batch in collector:
        assert_batch_as_collected(batch, env, loss.in_keys)
        buffer.extend(batch.reshape(-1))
        off_policy_steps(buffer, loss, optimisers, updater)
    collector.shutdown()

    out = loss(buffer.sample())
    assert all(torch.isfinite(out[k]) for k in loss.out_keys)
    for name, values in before.items():
        assert_all_changed(values, getattr(loss, name), name)
    assert_all_changed(before_policy, actor, "the collector's policy")


def test_coma_on_vmas():
    """COMALoss on-policy: TD(lambda) targets on each collected [E, T] batch, then minibatches from a
    buffer."""
    env = make_vmas()
    L = env_layout(env)
    net = dict(num_cells=HIDDEN, depth=1, group=L["group"])
    # epsilon: pymarl's exploration
    actor = make_actor(L["n_agents"], L["obs_dim"], L["n_actions"], epsilon=0.5, **net)
    critic = make_critic(L["n_agents"], L["obs_dim"], L["n_actions"], **net)
    loss = COMALoss(actor, critic, gamma=0.99, lmbda=0.8)
    loss.set_keys(action=L["action"], reward=L["reward"], done=L["done"], terminated=L["terminated"],
                  logits=(L["group"], "logits"), action_value=(L["group"], "action_value"),
                  value_target=(L["group"], "value_target"))
    target_copy = HardUpdate(loss, value_network_update_interval=1)
    optimisers = {"qvalue_loss": adam(loss.qvalue_network_params),
                  "actor_loss": adam(loss.actor_network_params)}
    before = {name: snapshot(getattr(loss, name)) for name in (
        "actor_network_params", "qvalue_network_params", "target_qvalue_network_params")}
    before_policy = snapshot(actor)

    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(FRAMES), sampler=SamplerWithoutReplacement(),
                                    batch_size=FRAMES // STEPS_PER_BATCH)
    collector = collector_for(env, actor)
    for batch in collector:
        assert_batch_as_collected(batch, env, loss.in_keys)
        target = loss.compute_value_target(batch)  # on the whole [E, T] batch, time last
        assert (target.shape == (NUM_ENVS, FRAMES // NUM_ENVS, L["n_agents"], 1)
                and torch.isfinite(target).all())
        buffer.empty()
        buffer.extend(batch.reshape(-1))
        for _ in range(STEPS_PER_BATCH):  # critic minibatches
            optimisers["qvalue_loss"].zero_grad()
            value = loss.qvalue_loss(buffer.sample())[0]
            assert torch.isfinite(value)
            value.backward()
            optimisers["qvalue_loss"].step()
        optimisers["actor_loss"].zero_grad()  # one policy step on the whole batch, with the updated critic
        value = loss.actor_loss(batch.reshape(-1))[0]
        assert torch.isfinite(value)
        value.backward()
        optimisers["actor_loss"].step()
        target_copy.step()
    collector.shutdown()

    out = loss(batch.reshape(-1))
    assert all(torch.isfinite(out[k]) for k in loss.out_keys)
    for name, values in before.items():
        assert_all_changed(values, getattr(loss, name), name)
    assert_all_changed(before_policy, actor, "the collector's policy")
    for key, value in loss.qvalue_network_params.items(True, True):  # the hard copy landed
        torch.testing.assert_close(loss.target_qvalue_network_params.get(key).data, value.data)


def test_mappo_on_vmas():
    """TorchRL's MAPPOLoss with our make_actor and make_centralised_value, GAE on each [E, T] batch."""
    env = make_vmas()
    L = env_layout(env)
    net = dict(num_cells=HIDDEN, depth=1, group=L["group"])
    actor = make_actor(L["n_agents"], L["obs_dim"], L["n_actions"], share_params=True, **net)
    critic = make_centralised_value(L["n_agents"], L["obs_dim"], **net)
    loss = MAPPOLoss(actor, critic, clip_epsilon=0.2, entropy_coeff=0.01, normalize_advantage=True)
    loss.set_keys(action=L["action"], reward=L["reward"], done=L["done"], terminated=L["terminated"],
                  sample_log_prob=(L["group"], "action_log_prob"), value=(L["group"], "state_value"))
    loss.make_value_estimator(gamma=0.99, lmbda=0.95)
    optimiser = torch.optim.Adam(loss.parameters(), lr=1e-3)
    before = snapshot(loss)
    before_policy = snapshot(actor)

    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(FRAMES), sampler=SamplerWithoutReplacement(),
                                    batch_size=FRAMES // STEPS_PER_BATCH)
    collector = collector_for(env, actor)
    for batch in collector:
        assert_batch_as_collected(batch, env, [("next", L["reward"]), ("next", "done"),
                                               ("next", "terminated"), L["action"],
                                               (L["group"], "action_log_prob")])
        with torch.no_grad():
            loss.value_estimator(batch, params=loss.critic_network_params,
                                 target_params=loss.target_critic_network_params)
        assert batch["advantage"].shape == (NUM_ENVS, FRAMES // NUM_ENVS, L["n_agents"], 1)
        buffer.empty()
        buffer.extend(batch.reshape(-1))
        for _ in range(STEPS_PER_BATCH):
            out = loss(buffer.sample())
            total = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
            assert torch.isfinite(total)
            optimiser.zero_grad()
            total.backward()
            optimiser.step()
    collector.shutdown()

    assert_all_changed(before, loss, "MAPPOLoss")
    assert_all_changed(before_policy, actor, "the collector's policy")
