"""VMAS from the training app: ``damac-train env=vmas env.scenario=give_way`` trains any algorithm with or
without lambda, evaluates greedily with VMAS's own success test, draws the task's walls in its figures, and
refuses what it cannot run with an error that names the key."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "train"))
from test_app import compose_cfg, read_rows  # noqa: E402

from torchrl_damac.train.app import run, to_run_config  # noqa: E402
from torchrl_damac.train.config import check_runnable  # noqa: E402

VMAS = ["env=vmas", "env.scenario=give_way"]
TINY = ["train.episodes=8", "train.eval_every=4", "train.checkpoint_every=4", "train.batch_size=32",
        "train.buffer_size=2000", "train.eval_episodes=2", "train.progress=false", "env.num_envs=4",
        "env.max_steps=20", "train.steps_per_batch=10", "train.steps_per_update=10", "logger=csv"]


def test_env_vmas_composes_with_its_defaults():
    cfg = to_run_config(compose_cfg(VMAS))
    assert (cfg.env.name, cfg.env.scenario, cfg.env.max_steps, dict(cfg.env.scenario_kwargs)) == (
        "vmas", "give_way", 200, {})
    kwargs = to_run_config(compose_cfg([*VMAS, "+env.scenario_kwargs.obs_noise=0.01"])).env.scenario_kwargs
    assert dict(kwargs) == {"obs_noise": 0.01}


@pytest.mark.parametrize("overrides, message", [
    (["env.map_file=docs/maps/two_doors.txt"], r"env.map_file='docs/maps/two_doors.txt' is not allowed: not "
                                               r"read with env.name=vmas"),
    (["env.agent_radius=0.1"], r"env.agent_radius=0.1 is not allowed: not read with env.name=vmas"),
    (["env.integrator=position_first"], r"env.integrator='position_first' is not allowed"),
    (["env.max_steps=null"], r"env.max_steps=None is not allowed: env.name=vmas needs an episode length"),
    (["env.scenario=null"], r"env.scenario=None is not allowed: env.name=vmas needs a VMAS scenario"),
    (["env.max_steps=30", "train.steps_per_batch=7"],
     r"train.steps_per_batch=7 is not allowed: it must divide"),
])
def test_bad_vmas_keys_are_named(overrides, message):
    with pytest.raises(ValueError, match=message):
        to_run_config(compose_cfg([*VMAS, *overrides]))


def test_a_vmas_key_with_our_scenario_is_refused():
    with pytest.raises(ValueError,
                       match=r"env.scenario='give_way' is not allowed: only read with env.name=vmas"):
        to_run_config(compose_cfg(["env=bottleneck", "env.scenario=give_way"]))


def test_an_unknown_vmas_scenario_lists_vmass_scenarios():
    pytest.importorskip("vmas")
    cfg = to_run_config(compose_cfg([*VMAS[:1], "env.scenario=giveway"]))
    with pytest.raises(ValueError, match=r"env.scenario='giveway' is not allowed: VMAS's scenarios are \[.*"
                                         r"'give_way'"):
        check_runnable(cfg)


def test_without_vmas_the_error_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "vmas", None)  # an import of vmas now fails
    cfg = to_run_config(compose_cfg(VMAS))  # a finished VMAS run's config still reads
    with pytest.raises(ValueError, match=r'needs the vmas package, which is not installed: pip install '
                                         r'"torchrl_damac\[vmas\]"'):
        check_runnable(cfg)


@pytest.mark.slow  # trains through the app on VMAS
@pytest.mark.parametrize("method, beta", [("damac", 1.0), ("mappo", 1.0)])  # lambda in the loss; shaping
def test_any_algorithm_trains_on_give_way_from_the_app(tmp_path, method, beta):
    pytest.importorskip("vmas")
    cfg = to_run_config(compose_cfg([*VMAS, f"method={method}", f"algo.beta={beta}", *TINY]))
    run(cfg, tmp_path)
    train, evals = read_rows(tmp_path / "train.csv"), read_rows(tmp_path / "eval.csv")
    assert len(train) == 8 and [int(r["episode"]) for r in evals] == [0, 4, 8]
    assert all(0.5 <= float(r["lambda"]) <= 1 for r in train)  # lambda from VMAS's walls, every episode
    assert all(float(r["success"]) in (0.0, 0.5, 1.0) for r in evals)  # 2 agents at their goals or not
    if method != "mappo":
        assert int(train[-1]["updates"]) > 0  # the off-policy methods updated
    for name in ("reward_curve.png", "heatmaps.png", "rollout.gif", "policy.pt", "finished.json"):
        assert (tmp_path / name).stat().st_size > 0, name
    assert json.loads((tmp_path / "finished.json").read_text())["episodes"] == 8
    from torchrl_damac.analysis.runs import read_run

    assert read_run(tmp_path).scenario == "give_way"  # the analysis's tables are headed by VMAS's scenario


@pytest.mark.slow
def test_a_vmas_run_evaluates_after_training_and_resumes(tmp_path):
    pytest.importorskip("vmas")
    from torchrl_damac.train.evaluate import evaluate_run
    from torchrl_damac.train.resume import resumed_config

    cfg = to_run_config(compose_cfg([*VMAS, "method=damac", *TINY]))
    run(cfg, tmp_path / "first")
    metrics = evaluate_run(tmp_path / "first", episodes=3, out=tmp_path / "eval")
    assert metrics["scenario"] == "give_way" and metrics["episodes"] == 3
    assert (tmp_path / "eval" / "heatmap.png").stat().st_size > 0
    # more episodes from the checkpoint: the networks, buffer and counters go on (the simulator's episodes
    # are new draws: a checkpoint holds no VMAS state)
    run(resumed_config(str(tmp_path / "first"), ["train.episodes=12"]), tmp_path / "unused")
    assert [int(r["episode"]) for r in read_rows(tmp_path / "first" / "eval.csv")] == [0, 4, 8, 12]


def _starts(env) -> torch.Tensor:
    """The agents' positions after a reset ``[B, n, 2]``."""
    return env.reset()["agents", "position"].clone()


def test_evaluation_leaves_the_training_episodes_alone():
    """Every VMAS env of a process draws from one random state and ``set_seed`` reseeds it: a greedy
    evaluation (which seeds its env with train.eval_seed) must not restart the training env's episodes."""
    pytest.importorskip("vmas")
    from torchrl_damac.train.builders import build_env
    from torchrl_damac.train.evaluation import greedy_rollout

    cfg = to_run_config(compose_cfg([*VMAS, *TINY]))
    n = None

    def policy(td):
        return td.set(("agents", "action"), torch.full((*td.batch_size, 2), n - 1, dtype=torch.int64))

    train_env = build_env(cfg, 2, seed=0)
    train_env.set_seed(3)
    expected = [_starts(train_env) for _ in range(3)]
    eval_env = build_env(cfg, 2, seed=1)
    n = eval_env.full_action_spec_unbatched["agents", "action"].space.n
    train_env.set_seed(3)
    got = [_starts(train_env)]
    data = greedy_rollout(eval_env, policy, 5, seed=7)
    got += [_starts(train_env), _starts(train_env)]
    assert all(torch.equal(x, y) for x, y in zip(got, expected))
    assert not torch.equal(expected[0], expected[1])  # resets do draw new starts
    assert data.shape == (2, 5) and ("next", "agents", "position") in data.keys(True)
    again = greedy_rollout(eval_env, policy, 5, seed=7)  # and the evaluation episodes are fixed
    assert torch.equal(again["next", "agents", "position"], data["next", "agents", "position"])


def test_the_task_reads_vmass_geometry_and_writes_positions():
    pytest.importorskip("vmas")
    from torchrl_damac.integrations.vmas_task import make_vmas_task_env, vmas_task

    env = make_vmas_task_env("give_way", 3, max_steps=6, seed=0)
    task = vmas_task(env)
    simulator = env.base_env._env
    assert (task.name, task.n_agents, task.max_steps) == ("give_way", 2, 6)
    assert task.agent_radius == pytest.approx(simulator.world.agents[0].shape.radius)
    assert task.goal_radius == pytest.approx(simulator.world.agents[0].goal.shape.radius)
    assert len(task.wall_boxes) + len(task.wall_segments) == 8  # give_way's 8 lines, all axis-aligned
    data = env.rollout(6, break_when_any_done=False)
    position = data["next", "agents", "position"]  # [3, 6, 2, 2]
    assert position.shape == (3, 6, 2, 2)
    assert torch.equal(position[:, -1], torch.stack([a.state.pos for a in simulator.world.agents], -2))
    goal = torch.stack([a.goal.state.pos for a in simulator.world.agents], -2)
    assert torch.equal(data["agents", "goal"][:, 0], goal)
    done, truncated = data["next", "done"][..., 0], data["next", "truncated"][..., 0]
    assert done[:, -1].all() and not done[:, :-1].any() and torch.equal(done, truncated)  # a time limit


def test_an_episode_that_ends_early_is_refused():
    from tensordict import TensorDict

    from torchrl_damac.train.accounting import EpisodeAccounting

    class Task:
        agent_radius, goal_radius, max_steps = 0.1, 0.1, 4

    done = torch.zeros(2, 4, 1, dtype=torch.bool)
    done[0, 1] = True  # env 0 ends at step 1 of 4
    batch = TensorDict({"agents": {"goal": torch.zeros(2, 4, 2, 2)},
                        "next": {"done": done, "agents": {"reward": torch.zeros(2, 4, 2, 1),
                                                          "position": torch.ones(2, 4, 2, 2)}}},
                       batch_size=[2, 4])
    with pytest.raises(ValueError, match="an episode ended before the last step of its batch"):
        EpisodeAccounting(Task()).add(batch, [], {"episodes": 0, "env_steps": 8, "updates": 0})


def _passage_with_agents_on_their_goals(ignore_scenario_done: bool):
    """passage, 2 envs, 4-step episodes, every agent moved onto its goal after the reset: VMAS's done() is
    true at the first step (passage ends its episodes when every agent is at its goal)."""
    from torchrl_damac.integrations.vmas_task import make_vmas_task_env

    env = make_vmas_task_env("passage", 2, max_steps=4, seed=0, ignore_scenario_done=ignore_scenario_done)
    td = env.reset()
    for agent in env.base_env._env.world.agents:
        agent.set_pos(agent.goal.state.pos.clone(), batch_index=None)
        agent.set_vel(torch.zeros_like(agent.state.vel), batch_index=None)
    td["agents", "action"] = torch.zeros(2, 5, dtype=torch.long)  # VMAS's discrete action 0: stay
    return env, td


def test_passage_ends_its_own_episodes_and_ignore_scenario_done_runs_them_to_max_steps():
    pytest.importorskip("vmas")
    env, td = _passage_with_agents_on_their_goals(ignore_scenario_done=False)
    first = env.step(td)["next"]
    assert first["terminated"].all() and first["done"].all() and not first["truncated"].any()

    env, td = _passage_with_agents_on_their_goals(ignore_scenario_done=True)
    ends = []
    for _ in range(4):
        td = env.step(td)
        ends.append(torch.stack([td["next", k][:, 0] for k in ("done", "terminated", "truncated")]))
        td = td["next"].clone()
        td["agents", "action"] = torch.zeros(2, 5, dtype=torch.long)
    ends = torch.stack(ends)  # [4 steps, (done, terminated, truncated), 2 envs]
    assert not ends[:, 1].any()  # the scenario's end is cleared at every step
    assert not ends[:3, 0].any() and ends[3, 0].all() and ends[3, 2].all()  # the time limit ends it


def test_ignore_scenario_done_is_a_vmas_key():
    cfg = to_run_config(compose_cfg([*VMAS, "env.scenario=passage", "env.ignore_scenario_done=true"]))
    assert cfg.env.ignore_scenario_done is True
    with pytest.raises(ValueError, match=r"env.ignore_scenario_done=True is not allowed: only read with "
                                         r"env.name=vmas"):
        to_run_config(compose_cfg(["env=bottleneck", "env.ignore_scenario_done=true"]))


def test_passage_trains_from_the_app_with_ignore_scenario_done(tmp_path):
    pytest.importorskip("vmas")
    cfg = to_run_config(compose_cfg([*VMAS, *TINY, "env.scenario=passage", "env.ignore_scenario_done=true",
                                     "method=mappo", "algo.beta=1"]))
    run(cfg, tmp_path)
    rows = read_rows(tmp_path / "train.csv")
    assert len(rows) == 8 and json.loads((tmp_path / "finished.json").read_text())["episodes"] == 8


def test_seeds_start_from_different_networks_and_episodes(tmp_path):
    """The training env's episodes follow the run's seed, not the evaluation env built after it (VMAS's
    envs share one random state)."""
    pytest.importorskip("vmas")
    from torchrl_damac.train import Trainer

    def first_state(seed, tmp):
        trainer = Trainer(to_run_config(compose_cfg([*VMAS, *TINY, f"seed={seed}"])), tmp)
        params = torch.cat([p.detach().reshape(-1) for p in trainer.loss.parameters()])
        return params, _starts(trainer.env)

    (a, start_a), (b, start_b), (c, start_c) = (first_state(s, tmp_path / f"run{k}")
                                                for k, s in enumerate((0, 1, 0)))
    assert not torch.equal(a, b) and not torch.equal(start_a, start_b)
    assert torch.equal(a, c) and torch.equal(start_a, start_c)  # and a seed is reproducible
