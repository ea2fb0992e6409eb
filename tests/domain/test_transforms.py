"""AStarLambda and LambdaRewardShaping inside TorchRL: specs, rollouts, collectors, replay buffers,
shaping."""
import math

import numpy as np
import pytest
import torch
from lambda_oracles import ascii_rows, cell_at, nearest_free_cells, reference_lambda
from tensordict import TensorDict
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import Compose, TransformedEnv
from torchrl.envs.utils import check_env_specs

from torchrl_damac import get_scenario, make_env
from torchrl_damac.domain import AStarLambda, LambdaRewardShaping

LAM = ("agents", "lambda")
REWARD = ("agents", "reward")


class ReplayActions:
    """A policy that plays a fixed action sequence ``[T, B, n]`` (same actions for two envs)."""

    def __init__(self, actions):
        self.actions, self.t = actions, 0

    def __call__(self, td):
        td.set(("agents", "action"), self.actions[self.t])
        self.t += 1
        return td


def random_actions(T, B, n, seed=0):
    return torch.randint(0, 5, (T, B, n), generator=torch.Generator().manual_seed(seed))


@pytest.mark.parametrize("name", ["bottleneck", "crossing_corridor"])
def test_check_env_specs(name):
    env = make_env(name, num_envs=3, seed=0, domain_knowledge=True)
    assert isinstance(env.transform, AStarLambda)
    check_env_specs(env)
    spec = env.observation_spec[LAM]
    assert spec.shape == (3, env.scenario.n_agents, 1) and spec.dtype == torch.float32


@pytest.mark.parametrize("floor", [0.0, 0.25, 0.5])
def test_lambda_spec_follows_the_floor(floor):
    """The spec's lower bound is the floor, and every lambda a rollout writes lies in the spec."""
    env = make_env("crossing_corridor", num_envs=16, seed=0, domain_knowledge=True,
                   lambda_kwargs={"floor": floor})
    check_env_specs(env, seed=0)
    spec = env.observation_spec[LAM]
    assert float(spec.space.low.min()) == floor and float(spec.space.high.max()) == 1.0
    lam = env.rollout(40, break_when_any_done=False).get(("next", *LAM))
    assert spec.is_in(lam[:, 0]) and all(spec.is_in(lam[:, t]) for t in range(lam.shape[1]))
    if floor < 0.5:
        assert float(lam.min()) < 0.5  # the case the old fixed [0.5, 1] spec rejected


def test_check_env_specs_float64_and_lambda_kwargs():
    env = make_env("bottleneck", num_envs=2, seed=0, dtype=torch.float64, domain_knowledge=True,
                   lambda_kwargs=dict(resolution=0.125, connectivity=4, solver="bfs"))
    assert env.transform.field.grid.resolution == 0.125 and env.transform.field.connectivity == 4
    check_env_specs(env)
    assert env.reset()[LAM].dtype == torch.float64


@pytest.mark.parametrize("name", ["bottleneck", "crossing_corridor"])
def test_batched_lookup_equals_a_loop(name):
    """Random positions and goals anywhere in the bounds (walls included: those map to the nearest
    free cell)."""
    scenario = get_scenario(name)
    rows = ascii_rows(name)
    lam_ref, _, _ = reference_lambda(rows)
    transform = AStarLambda(scenario)
    x0, y0, x1, y1 = scenario.bounds
    g = torch.Generator().manual_seed(1)
    B, n = 64, scenario.n_agents
    lo, hi = torch.tensor([x0, y0]), torch.tensor([x1, y1])
    pos = lo + torch.rand(B, n, 2, generator=g) * (hi - lo)
    goal = lo + torch.rand(B, n, 2, generator=g) * (hi - lo)
    td = TensorDict({"agents": TensorDict({"position": pos, "goal": goal}, batch_size=(B, n))},
                    batch_size=(B,))
    lam = transform(td)[LAM]
    assert lam.shape == (B, n, 1)
    for b in range(B):
        for i in range(n):
            ps = nearest_free_cells(rows, cell_at(rows, *pos[b, i].tolist()))
            gs = nearest_free_cells(rows, cell_at(rows, *goal[b, i].tolist()))
            allowed = [lam_ref(p, q) for p in ps for q in gs]  # ties of the nearest free cell
            assert any(math.isclose(lam[b, i, 0].item(), a, abs_tol=1e-6) for a in allowed), (b, i)


def test_rollout_root_at_t_plus_1_is_next_at_t():
    """Short episodes so that auto-resets happen inside the rollout."""
    env = make_env("bottleneck", num_envs=4, seed=3, max_steps=7, domain_knowledge=True)
    data = env.rollout(20, break_when_any_done=False)  # [B, T]
    transform = env.transform
    root, nxt = data[LAM], data[("next", *LAM)]
    assert ((root > 0) & (root <= 1)).all() and ((nxt > 0) & (nxt <= 1)).all()
    done = data["next", "done"][:, :-1, 0]  # [B, T - 1]
    assert done.any() and (~done).any()
    np.testing.assert_array_equal(root[:, 1:][~done].numpy(), nxt[:, :-1][~done].numpy())
    # every stored lambda belongs to the position stored beside it (reset rows included)
    for td in (data, data["next"]):
        expected = transform.lookup(td["agents", "position"], td["agents", "goal"]).unsqueeze(-1)
        np.testing.assert_array_equal(td[LAM].numpy(), expected.numpy())
    # at a reset the new episode's root lambda is that of the new start, not the old end
    assert not torch.equal(root[:, 1:][done], nxt[:, :-1][done])


def test_collector_data():
    def make():
        return make_env("crossing_corridor", num_envs=2, seed=0, domain_knowledge=True)

    collector = Collector(make, policy=None, frames_per_batch=40, total_frames=40)
    data = next(iter(collector))
    collector.shutdown()
    assert data[LAM].shape == (2, 20, 6, 1)
    not_done = ~data["next", "done"][:, :-1, 0]
    torch.testing.assert_close(data[LAM][:, 1:][not_done], data[("next", *LAM)][:, :-1][not_done],
                               rtol=0, atol=0)


def test_forward_on_replay_buffer_data():
    env = make_env("bottleneck", num_envs=4, seed=5, domain_knowledge=True)
    data = env.rollout(10, break_when_any_done=False).reshape(-1)
    stripped = data.exclude(LAM, ("next", *LAM))
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(100), batch_size=16,
                                transform=AStarLambda("bottleneck"))
    rb.extend(stripped)
    sample = rb.sample()
    index = sample["index"]
    torch.testing.assert_close(sample[LAM], data[LAM][index], rtol=0, atol=0)
    torch.testing.assert_close(sample[("next", *LAM)], data[("next", *LAM)][index], rtol=0, atol=0)


def rewards(transform, actions, beta_seed=11):
    env = TransformedEnv(make_env("bottleneck", num_envs=4, seed=beta_seed, max_steps=6), transform)
    return env.rollout(actions.shape[0], policy=ReplayActions(actions), break_when_any_done=False)


@pytest.mark.parametrize("reading, where", [("next", ("next",)), ("current", ())])
def test_shaping_adds_exactly_beta_lambda(reading, where):
    actions = random_actions(15, 4, 3)
    beta = 0.7
    plain = rewards(AStarLambda("bottleneck"), actions)
    shaped = rewards(Compose(AStarLambda("bottleneck"), LambdaRewardShaping(beta, reading=reading)), actions)
    torch.testing.assert_close(shaped["agents", "position"], plain["agents", "position"], rtol=0, atol=0)
    lam = plain[(*where, *LAM)]
    diff = shaped[("next", *REWARD)] - plain[("next", *REWARD)]
    torch.testing.assert_close(diff, beta * lam, rtol=0, atol=1e-6)
    assert (diff > 0).all()


def test_potential_shaping_adds_beta_times_gamma_lambda_next_minus_lambda():
    """reading='potential': r + beta (gamma lambda(o') (1 - terminated) - lambda(o)), checked against the
    unshaped rollout's own lambda; at gamma = 1 an episode's bonuses telescope to
    beta (lambda_T - lambda_0)."""
    actions = random_actions(15, 4, 3)
    beta, gamma = 0.7, 0.9
    plain = rewards(AStarLambda("bottleneck"), actions)
    shaped = rewards(Compose(AStarLambda("bottleneck"),
                             LambdaRewardShaping(beta, reading="potential", gamma=gamma)), actions)
    diff = shaped[("next", *REWARD)] - plain[("next", *REWARD)]
    expected = beta * (gamma * plain[("next", *LAM)] - plain[LAM])
    torch.testing.assert_close(diff, expected, rtol=0, atol=1e-6)
    whole = rewards(Compose(AStarLambda("bottleneck"),
                            LambdaRewardShaping(beta, reading="potential", gamma=1)), actions)
    first = slice(0, 6)  # the first episode (max_steps=6): the bonuses telescope within an episode
    total = (whole[("next", *REWARD)] - plain[("next", *REWARD)])[:, first].sum(1)  # [E, n, 1]
    torch.testing.assert_close(total, beta * (plain[("next", *LAM)][:, 5] - plain[LAM][:, 0]), rtol=0,
                               atol=1e-5)


def test_potential_shaping_ends_at_termination_and_needs_gamma():
    lam_now, lam_next = torch.full((2, 3, 1), 0.6), torch.full((2, 3, 1), 0.8)
    from tensordict import TensorDict

    data = TensorDict({"agents": {"lambda": lam_now},
                       "next": {"agents": {"lambda": lam_next, "reward": torch.zeros(2, 3, 1)},
                                "terminated": torch.tensor([[False], [True]])}}, batch_size=[2])
    LambdaRewardShaping(1.0, reading="potential", gamma=0.5)(data)
    torch.testing.assert_close(data["next", "agents", "reward"][:, :, 0],
                               torch.tensor([[0.5 * 0.8 - 0.6] * 3, [-0.6] * 3]))
    with pytest.raises(ValueError, match=r"reading='potential' needs the learner's discount gamma in "
                                         r"\[0, 1\], got gamma=None"):
        LambdaRewardShaping(1.0, reading="potential")


def test_shaping_on_replay_data():
    env = make_env("bottleneck", num_envs=2, seed=0, domain_knowledge=True)
    data = env.rollout(5).reshape(-1)
    before = data[("next", *REWARD)].clone()
    LambdaRewardShaping(2.0)(data)
    torch.testing.assert_close(data[("next", *REWARD)], before + 2.0 * data[("next", *LAM)],
                               rtol=0, atol=1e-6)


def test_shaping_keeps_a_single_reward_key():
    env = TransformedEnv(make_env("bottleneck", num_envs=2, seed=0),
                         Compose(AStarLambda("bottleneck"), LambdaRewardShaping(1.0)))
    assert env.reward_keys == [REWARD]
    check_env_specs(env)


@pytest.mark.parametrize("beta", [-0.1, float("nan"), float("inf"), "1", True])
def test_bad_beta(beta):
    with pytest.raises(ValueError, match="beta must be a finite number >= 0"):
        LambdaRewardShaping(beta)


def test_bad_reading_and_missing_lambda():
    with pytest.raises(ValueError, match=r"reading must be one of \['next', 'current', 'potential'\]"):
        LambdaRewardShaping(1.0, reading="previous")
    env = TransformedEnv(make_env("bottleneck", num_envs=2, seed=0), LambdaRewardShaping(1.0))
    with pytest.raises(KeyError, match="put AStarLambda before this transform"):
        env.rollout(2)


def test_bad_lookup_shapes():
    transform = AStarLambda("bottleneck")
    with pytest.raises(ValueError, match=r"must both have shape \[\*B, n, 2\]"):
        transform.lookup(torch.zeros(2, 3, 2), torch.zeros(2, 3, 3))


@pytest.mark.parametrize("attach", ["TransformedEnv", "append_transform", "Compose"])
def test_a_transform_built_for_another_scenario_is_refused_naming_both(attach):
    env = make_env("crossing_corridor", num_envs=2, seed=0)
    lam = AStarLambda(get_scenario("bottleneck"))
    with pytest.raises(ValueError, match=r"built for scenario 'bottleneck' .* has scenario "
                                         r"'crossing_corridor', with other bounds .* walls"):
        if attach == "TransformedEnv":
            TransformedEnv(env, lam)
        elif attach == "append_transform":
            TransformedEnv(env).append_transform(lam)
        else:
            TransformedEnv(env, Compose(lam, LambdaRewardShaping(beta=1.0)))


def test_a_transform_is_refused_on_a_layout_that_changes_lambda_and_kept_on_one_that_does_not():
    with pytest.raises(ValueError, match=r"scenario 'bottleneck' .* agent_radius 0.075 vs 0.05"):
        TransformedEnv(make_env("bottleneck", agent_radius=0.05), AStarLambda("bottleneck"))
    # the agent count and episode length change no lambda value: the 3-agent transform serves 5 agents
    env = TransformedEnv(make_env("bottleneck", num_envs=2, n_agents=5, max_steps=50),
                         AStarLambda("bottleneck"))
    assert env.reset()[LAM].shape == (2, 5, 1)
