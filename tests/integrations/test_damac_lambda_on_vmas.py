"""DAMAC with lambda on an environment we did not write: ``DAMACLoss`` at beta = 1 on VMAS's ``give_way``
(discrete actions) through TorchRL's ``Collector`` and replay buffer, lambda from :class:`VmasLambda`.

What must hold: the collected batches carry lambda for every agent and step, the critic's target is
``r + beta * lambda(o') + gamma * (1 - terminated) * V'`` (so lambda moves it by exactly ``beta * lambda``
against beta = 0 on the same batch and networks), and a few updates move every parameter set."""
from __future__ import annotations

import copy

import pytest

pytest.importorskip("vmas")

import torch  # noqa: E402
from torchrl.collectors import Collector  # noqa: E402
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer  # noqa: E402
from torchrl.objectives import SoftUpdate  # noqa: E402

from torchrl_damac.integrations.vmas import make_vmas_env  # noqa: E402
from torchrl_damac.modules import make_actor, make_critic  # noqa: E402
from torchrl_damac.objectives import DAMACLoss  # noqa: E402

NUM_ENVS, MAX_STEPS = 4, 25


def test_damac_at_beta_1_trains_on_vmas_give_way_with_lambda():
    torch.manual_seed(0)
    env = make_vmas_env("give_way", num_envs=NUM_ENVS, seed=0, continuous_actions=False, max_steps=MAX_STEPS,
                        lambda_kwargs={"cell_size": 0.08})
    n_agents = len(env.group_map["agents"])
    obs_dim = env.full_observation_spec_unbatched["agents", "observation"].shape[-1]
    n_actions = env.full_action_spec_unbatched["agents", "action"].space.n
    actor = make_actor(n_agents, obs_dim, n_actions, num_cells=32, depth=1)
    critic = make_critic(n_agents, obs_dim, n_actions, num_cells=32, depth=1)
    loss = DAMACLoss(actor, critic, beta=1.0, entropy_coeff=0.01)
    loss.set_keys(done="done", terminated="terminated")  # VMAS: at the root, no "truncated"
    loss.make_value_estimator(gamma=0.99)
    optimisers = {"qvalue_loss": torch.optim.Adam(loss.qvalue_network_params.values(True, True), lr=1e-3),
                  "actor_loss": torch.optim.Adam(loss.actor_network_params.values(True, True), lr=1e-3)}
    updater = SoftUpdate(loss, tau=0.05)
    before = {k: v.detach().clone() for k, v in loss.state_dict().items() if v.is_floating_point()}
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(2_000), batch_size=64)
    frames = NUM_ENVS * MAX_STEPS  # one episode per env a batch
    collector = Collector(env, actor, frames_per_batch=frames, total_frames=2 * frames,
                          auto_register_policy_transforms=False)
    for batch in collector:
        lam = batch["next", "agents", "lambda"]  # [E, T, n, 1]
        assert lam.shape == (NUM_ENVS, MAX_STEPS, n_agents, 1)
        assert ((lam >= 0.5) & (lam <= 1.0)).all()  # Algorithm 2's normalisation (floor 0.5)
        assert lam.unique().numel() > 1  # it varies with where the agents are (see test_vmas.py)
        buffer.extend(batch.reshape(-1))
        for _ in range(3):
            sample = buffer.sample()
            for term, optimiser in optimisers.items():
                optimiser.zero_grad()
                getattr(loss, term)(sample)[0].backward()
                optimiser.step()
            updater.step()
    collector.shutdown()

    sample = buffer.sample()
    without = copy.deepcopy(loss)
    without.beta = 0.0
    torch.manual_seed(1)  # the target's next actions are drawn from the target policy: the same draw twice
    with_lambda_target = loss.qvalue_loss(sample)[1]["target"]
    torch.manual_seed(1)
    plain_target = without.qvalue_loss(sample)[1]["target"]
    torch.testing.assert_close(with_lambda_target - plain_target, sample["next", "agents", "lambda"])
    after = loss.state_dict()
    moved = [k for k in before if not torch.equal(before[k], after[k])]
    assert any("actor_network" in k for k in moved) and any("qvalue_network" in k for k in moved)
    assert any("target_qvalue" in k for k in moved)
