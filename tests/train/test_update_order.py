"""The Trainer's gradient step follows Algorithm 1: critic step (eq. 2), then the policy step (eq. 3)
with the *updated* critic on the same batch, then both targets; and update cycles are counted as MAAC
counts them."""
from __future__ import annotations

import copy

import numpy as np
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_damac.train import RunConfig, Trainer
from torchrl_damac.algorithms import DamacConfig
from torchrl_damac.train.config import EnvConfig, TrainConfig


def tiny_trainer(tmp_path, **train) -> Trainer:
    cfg = RunConfig(
        env=EnvConfig(name="bottleneck", num_envs=4, max_steps=20),
        algo=DamacConfig(hidden=16, entropy_coeff=0.01),
        train=TrainConfig(episodes=4, batch_size=32, buffer_size=1000, steps_per_batch=10, progress=False,
                          **train),
    )
    trainer = Trainer(cfg, tmp_path)
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        rollout = trainer.env.rollout(20, trainer.actor, break_when_any_done=False)
    trainer._store(rollout)
    return trainer


def plain_actor_step(loss, actor_opt, sample, critic_params, generator_state):
    """Eq. 3 in plain torch with the given critic parameters, then the actor's Adam step.

    ``u ~ pi(o)`` is drawn by inverting the CDF with the RNG at ``generator_state`` (the draw the loss
    makes); ``A_i = Q_i(o, (u_i, u_-i)) - sum_u' pi_i(u') Q_i(o, (u', u_-i))``;
    ``loss = -mean_{b,i} log pi_i(u_i) sg(A_i + beta lambda_i) - c_H mean H(pi_i)``.
    """
    with loss.actor_network_params.to_module(loss.actor_network):
        logits = loss.actor_network.module[0](sample.select(("agents", "observation")))["agents", "logits"]
    log_pi = torch.log_softmax(logits, -1)  # [B, n, A]
    pi = log_pi.exp()
    torch.set_rng_state(generator_state)
    u = (pi.detach().cumsum(-1) <= torch.rand(*pi.shape[:-1], 1)).sum(-1).clamp_max(pi.shape[-1] - 1)
    critic_in = sample.select(("agents", "observation")).clone()
    critic_in.set(("agents", "action"), u)
    with torch.no_grad(), critic_params.to_module(loss.qvalue_network):
        q = loss.qvalue_network(critic_in)["agents", "action_value"]  # [B, n, A]
    advantage = q.gather(-1, u.unsqueeze(-1)).squeeze(-1) - (pi.detach() * q).sum(-1)
    weight = advantage + loss.beta * sample.get(("next", "agents", "lambda")).squeeze(-1)
    entropy = -(pi * log_pi).sum(-1)
    actor_loss = (-(log_pi.gather(-1, u.unsqueeze(-1)).squeeze(-1) * weight).mean()
                  - loss.entropy_coeff * entropy.mean())
    actor_opt.zero_grad(set_to_none=True)
    actor_loss.backward()
    actor_opt.step()


def _actor_after_reference(trainer, critic_params_fn):
    """The actor parameters after one update computed independently; ``critic_params_fn(ref)`` picks the
    critic the policy step reads (the updated one in Algorithm 1's order)."""
    ref = copy.deepcopy(trainer)
    ref.optimisers = ref.algorithm.make_optimisers()  # a deep copy's optimisers hold orphan tensors
    for name, opt in ref.optimisers.items():
        opt.load_state_dict(trainer.optimisers[name].state_dict())
    torch.manual_seed(7)
    sample = ref.buffer.sample()
    loss_q, _ = ref.loss.qvalue_loss(sample)
    critic_before = ref.loss.qvalue_network_params.detach().clone()
    ref.optimisers["critic"].zero_grad(set_to_none=True)
    loss_q.backward()
    ref.optimisers["critic"].step()
    state = torch.get_rng_state()
    plain_actor_step(ref.loss, ref.optimisers["actor"], sample, critic_params_fn(ref, critic_before), state)
    return ref.loss.actor_network_params.detach().clone()


def test_policy_step_reads_the_updated_critic(tmp_path):
    trainer = tiny_trainer(tmp_path)
    sequential = _actor_after_reference(trainer, lambda ref, before: ref.loss.qvalue_network_params)
    simultaneous = _actor_after_reference(trainer, lambda ref, before: before)
    actor_before = trainer.loss.actor_network_params.detach().clone()
    torch.manual_seed(7)
    trainer.update()
    after = trainer.loss.actor_network_params.detach()
    step = lambda p: torch.cat([(v - actor_before.get(k)).flatten() for k, v in p.items(True, True)])  # noqa: E731
    got, want, other = step(after), step(sequential), step(simultaneous)
    torch.testing.assert_close(got, want, rtol=1e-4, atol=1e-7)
    # the two orders are different updates: the check above can tell them apart
    assert (want - other).norm() > 1e-3 * want.norm()


def test_targets_move_after_both_steps(tmp_path):
    """After one update, each target is (1 - tau) old target + tau *updated* parameters."""
    trainer = tiny_trainer(tmp_path)
    tau = trainer.cfg.algo.tau
    old_targets = {k: trainer.loss.__getattr__(f"target_{k}").detach().clone()
                   for k in ("actor_network_params", "qvalue_network_params")}
    trainer.update()
    for k, old in old_targets.items():
        new_params = getattr(trainer.loss, k).detach()
        want = old.apply(lambda t, p: (1 - tau) * t + tau * p, new_params)
        torch.testing.assert_close(getattr(trainer.loss, f"target_{k}").detach(), want)


def maac_cycles(env_steps_before, buffer_len_before, envs, steps, every, batch_size, capacity):
    """MAAC's per-step rule, step by step: after each parallel step, ``t += envs``; a cycle fires when
    ``t % every < envs`` and the buffer holds one batch."""
    cycles, t, length = 0, env_steps_before, buffer_len_before
    for _ in range(steps):
        t += envs
        length = min(length + envs, capacity)
        if length >= batch_size and t % every < envs:
            cycles += 1
    return cycles


def test_update_cycles_follow_maacs_per_step_rule(tmp_path):
    trainer = tiny_trainer(tmp_path, steps_per_update=20)
    t = trainer.cfg.train
    rng = np.random.default_rng(0)
    for _ in range(200):
        envs, steps = int(rng.integers(1, 9)), int(rng.integers(1, 12))
        before = int(rng.integers(0, 400))
        length = int(rng.integers(0, 60))
        want = maac_cycles(before, length, envs, steps, t.steps_per_update, t.batch_size, t.buffer_size)
        assert trainer._update_cycles_due(before, length, (envs, steps)) == want, (
            before, length, envs, steps)
    # the review's case: 8 rollouts, 10 steps a batch, 100 steps a cycle, batch 1024: a cycle crossed
    # while the buffer held fewer than 1024 transitions is skipped
    (trainer.cfg.train.batch_size, trainer.cfg.train.steps_per_update,
     trainer.cfg.train.buffer_size) = 1024, 100, 10**6
    total = sum(trainer._update_cycles_due(80 * k, 80 * k, (8, 10)) for k in range(40))
    assert total == maac_cycles(0, 0, 8, 400, 100, 1024, 10**6)
