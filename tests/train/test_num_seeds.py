"""``train.num_seeds``: independent replicas side by side in one process (torchrl_damac/train/replicas.py).

What the replicas must be: independent (one replica's parameters and data never reach another's update),
each on its own random numbers, each starting where the single run of its seed starts, with the files of
a single run, deterministic, and resumable after a kill.
"""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_damac.algorithms import (ComaConfig, DamacConfig, MaacConfig, MaddpgConfig, MappoConfig,
                                      build_algorithm)
from torchrl_damac.algorithms.base import clip_grad_norm_per_replica_
from torchrl_damac.train import Trainer
from torchrl_damac.train.app import run, to_run_config
from torchrl_damac.train.replicas import ReplicaSampler, build_replica_buffer

from test_app import TINY, compose_cfg, kill_9_after_first_checkpoint, read_rows

N, OBS, A = 3, 18, 5


def _sample(rows: int, seed: int = 0) -> TensorDict:
    """A replay sample of ``rows`` random transitions (the keys DAMACLoss reads)."""
    g = torch.Generator().manual_seed(seed)
    agents = lambda: TensorDict({"observation": torch.randn(rows, N, OBS, generator=g),  # noqa: E731
                                 "lambda": torch.rand(rows, N, 1, generator=g)}, [rows, N])
    current, following = agents(), agents()
    current.set("action", torch.randint(A, (rows, N), generator=g))
    following.set("reward", torch.randn(rows, N, 1, generator=g))
    flags = torch.zeros(rows, 1, dtype=torch.bool)
    return TensorDict({"agents": current, "next": TensorDict({"agents": following, "done": flags,
                                                              "terminated": flags}, [rows])}, [rows])


def _rows(tensor: torch.Tensor, replica: int, replicas: int) -> torch.Tensor:
    """Replica ``replica``'s rows of a replicated parameter (its first dimension is R replica-major blocks:
    ``[R*n, ...]`` for per-agent layers, ``[R*out, in]`` for MAAC's shared attention layers)."""
    rows = tensor.shape[0] // replicas
    return tensor[replica * rows:(replica + 1) * rows]


def _params(algorithm) -> dict:
    return {k: v.detach().clone() for k, v in algorithm.loss.state_dict().items() if v.ndim}


#: the methods with replicas: DAMAC, DAMAC with gradient clipping active, MADDPG and MAAC (both clip),
#: and on-policy COMA (4 critic minibatches and a target copy every 2 critic steps, so within an update)
REPLICATED = {"damac": lambda: DamacConfig(entropy_coeff=0.01),
              "damac_clipped": lambda: DamacConfig(max_grad_norm=0.05, critic_max_grad_norm=0.2),
              "maddpg": lambda: MaddpgConfig(max_grad_norm=0.05),
              "maac": lambda: MaacConfig(max_grad_norm=0.05, critic_max_grad_norm=0.5),
              "coma": lambda: ComaConfig(critic_minibatches=4, target_update_interval=2)}


@pytest.mark.parametrize("method", list(REPLICATED))
def test_one_replica_never_reaches_another_replicas_update(method):
    """Perturb replica 1's parameters and data: replicas 0 and 2 update bit for bit as before.

    The data is a replay sample ``[R*B]`` (off-policy) or, for COMA, a batch of trajectories ``[R*E, T]``;
    either way replica r's rows are the r-th block of the first dimension."""
    R, rows = 3, 64
    algorithm, perturbed = [build_algorithm(REPLICATED[method](), N, OBS, A, replicas=R)
                            for _ in range(2) if torch.manual_seed(0)]  # the same initial networks
    # (not copy.deepcopy: the copied optimisers would keep stepping the original TensorDictParams)
    with torch.no_grad():
        for p in perturbed.loss.actor_network_params.values(True, True):
            if p.ndim:  # not COMA's exploration epsilon, one schedule for all
                _rows(p, 1, R).add_(torch.randn_like(_rows(p, 1, R)))
        for p in perturbed.loss.qvalue_network_params.values(True, True):
            _rows(p, 1, R).mul_(3.0)
    as_batch = (lambda td: td.reshape(-1, 8)) if method == "coma" else (lambda td: td)  # noqa: E731  [R*E, T=8]
    data = as_batch(_sample(R * rows))
    other = data.clone()
    block = data.shape[0] // R
    other[block:2 * block] = as_batch(_sample(rows, seed=7))  # replica 1's rows: other transitions
    outs = []
    for alg, sample in ((algorithm, data), (perturbed, other)):
        torch.manual_seed(1)  # the same random numbers for both
        for _ in range(3):
            out = alg.update(sample.clone())
        outs.append(out)
    after, after_perturbed = _params(algorithm), _params(perturbed)
    for key, value in after.items():
        for r in (0, 2):
            assert torch.equal(_rows(value, r, R), _rows(after_perturbed[key], r, R)), (key, r)
    moved = [k for k in after if not torch.equal(_rows(after[k], 1, R), _rows(after_perturbed[k], 1, R))]
    assert moved, "replica 1 did not see its own perturbation"
    diagnostics = ("loss_actor", "loss_qvalue", "td_error", "q_mean", "target_mean", "entropy") + (
        () if method == "maddpg" else ("advantage_abs", "advantage_std"))
    for key in diagnostics:  # per-replica diagnostics, [R]
        assert outs[0][key].shape == (R,)
        assert outs[0][key][0] == outs[1][key][0] and outs[0][key][2] == outs[1][key][2]
        assert outs[0][key][1] != outs[1][key][1]
    if method == "coma":
        assert outs[0]["gradient_steps"] == 4 + 1  # one update: 4 critic minibatches, 1 policy step


def test_coma_replicas_permute_their_own_rows():
    """Each critic minibatch holds the same number of rows of every replica, and each replica's rows are a
    permutation of its own block (no row of another replica)."""
    R, rows = 3, 60
    coma = build_algorithm(ComaConfig(critic_minibatches=4), N, OBS, A, replicas=R)
    chunks = coma._minibatches(rows, "cpu")
    assert len(chunks) == 4
    per = rows // R
    for chunk in chunks:
        blocks = chunk.reshape(R, -1)
        for r in range(R):
            assert ((blocks[r] >= r * per) & (blocks[r] < (r + 1) * per)).all()
    seen = torch.cat([c.reshape(R, -1) for c in chunks], 1)  # [R, per]
    for r in range(R):
        assert torch.equal(seen[r].sort().values, torch.arange(r * per, (r + 1) * per))
    assert not torch.equal(seen[0] - seen[0].min(), seen[1] - seen[1].min())  # their own permutations


@pytest.mark.parametrize("config", [DamacConfig, MaddpgConfig, MaacConfig])
def test_a_replicas_critic_step_is_the_single_runs_step(config):
    """Replica 0 of a replicated update on ``[R*B]`` takes the critic step a single run takes on its B
    rows."""
    R, B = 2, 32
    torch.manual_seed(0)
    single = build_algorithm(config(), N, OBS, A)
    replicated = build_algorithm(config(), N, OBS, A, replicas=R)
    state = replicated.loss.state_dict()
    for key, value in single.loss.state_dict().items():  # both replicas start from the single run's networks
        if value.ndim:
            state[key] = torch.cat([value] * R)
    replicated.loss.load_state_dict(state)
    data = _sample(R * B)
    torch.manual_seed(3)
    single_loss, _ = single.loss.qvalue_loss(data[:B])
    torch.manual_seed(3)  # the first B*n uniforms of the replicated draw are the single run's
    per_sample, _ = replicated.loss.qvalue_loss(data)
    torch.testing.assert_close(per_sample.reshape(R, B).mean(1)[0], single_loss)
    # the loss is per replica: replica 1 has other rows and so another loss
    assert not torch.allclose(per_sample.reshape(R, B).mean(1)[1], single_loss)


def test_per_replica_clipping_is_each_replicas_own_clip_grad_norm():
    """Each replica's rows of every gradient are clipped as ``torch.nn.utils.clip_grad_norm_`` clips that
    replica's parameters alone (replica 1 far above the bound, replica 0 below it, replica 2 near it)."""
    R, n = 3, 2
    torch.manual_seed(0)
    params = [torch.nn.Parameter(torch.zeros(R * n, *shape)) for shape in ((4, 3), (4,), (1, 4))]
    for p in params:
        p.grad = torch.randn_like(p)
        p.grad[n:2 * n] *= 50.0
        p.grad[:n] *= 0.01
    expected_grads, expected_norms = [], []
    for r in range(R):
        own = [torch.nn.Parameter(p[r * n:(r + 1) * n].detach().clone()) for p in params]
        for o, p in zip(own, params):
            o.grad = p.grad[r * n:(r + 1) * n].clone()
        expected_norms.append(torch.nn.utils.clip_grad_norm_(own, max_norm=1.0))
        expected_grads.append([o.grad for o in own])
    norms = clip_grad_norm_per_replica_(params, max_norm=1.0, replicas=R)
    torch.testing.assert_close(norms, torch.stack(expected_norms))
    assert norms[0] < 1.0 < norms[1]
    for r in range(R):
        for p, expected in zip(params, expected_grads[r]):
            torch.testing.assert_close(p.grad[r * n:(r + 1) * n], expected)


def test_each_replica_draws_its_own_random_numbers():
    """Identical replicas on identical observations still sample different actions (own exploration)."""
    R, B = 2, 256
    torch.manual_seed(0)
    algorithm = build_algorithm(DamacConfig(), N, OBS, A, replicas=R)
    state = algorithm.loss.state_dict()
    for key, value in state.items():
        if value.ndim:
            state[key] = torch.cat([_rows(value, 0, R)] * R)
    algorithm.loss.load_state_dict(state)
    obs = torch.randn(B, N, OBS).repeat(R, 1, 1)  # the same B observations for both replicas
    td = TensorDict({"agents": TensorDict({"observation": obs}, [R * B, N])}, [R * B])
    with set_exploration_type(ExplorationType.RANDOM):  # as the collector samples
        action = algorithm.actor(td)["agents", "action"]
    logits = td["agents", "logits"]
    assert torch.equal(logits[:B], logits[B:])  # the same policy...
    assert not torch.equal(action[:B], action[B:])  # ...with its own draws


def test_replica_sampler_draws_each_replica_from_its_own_column():
    R, B = 3, 50
    buffer = build_replica_buffer(buffer_size=100, batch_size=B, replicas=R, device="cpu")
    replica_of_row = torch.arange(R).expand(40, R)  # 40 transitions of each replica, tagged with it
    buffer.extend(TensorDict({"who": replica_of_row, "t": torch.arange(40).unsqueeze(1).expand(40, R)},
                             [40, R]))
    sample = buffer.sample()
    assert sample.shape == (R * B,)
    assert torch.equal(sample["who"], torch.arange(R).repeat_interleave(B))  # replica-major, own column
    torch.manual_seed(0)
    slots = ReplicaSampler(R).sample(buffer.storage, R * B)[0][0].reshape(R, B)
    assert not torch.equal(slots[0], slots[1])  # the replicas' draws are not the same indices


def _cfg(*extra):
    return to_run_config(compose_cfg([*TINY, "logger=none", *extra]))


@pytest.mark.slow  # trains through the app
def test_maac_normalises_each_replicas_rewards_by_its_own_column(tmp_path):
    """MAAC's reward normalisation with replicas: replica r's sampled rewards become (r - mean_r) / std_r
    over the rewards in replica r's column of the buffer (numpy's std, ddof 0), per agent."""
    import numpy as np

    trainer = Trainer(_cfg("algo=maac", "train.num_seeds=2", "train.episodes=6", "train.eval_every=0",
                           "train.checkpoint_every=0"), tmp_path)
    trainer.train()
    # what the storage holds: the raw rewards (reading through the buffer applies its transforms), [N, R]
    stored = trainer.buffer.storage[: len(trainer.buffer)].clone()
    raw = stored.get(("next", "agents", "reward")).numpy()  # [N, R, n, 1]
    mean, std = trainer.reward_statistics()
    assert mean.shape == (2, raw.shape[2], 1)
    for r in range(2):
        np.testing.assert_allclose(mean[r].numpy(), raw[:, r].mean(0), rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(std[r].numpy(), raw[:, r].std(0), rtol=1e-5)
    assert not np.allclose(raw[:, 0].mean(0), raw[:, 1].mean(0))  # the replicas' statistics differ
    B = 5
    # a replica-major sample of known transitions, through the buffer (and so its transforms): replica 0's
    # slots 0..B-1, replica 1's slots B..2B-1
    trainer.buffer.set_sampler(_FixedSampler((torch.arange(2 * B), torch.arange(2).repeat_interleave(B))))
    seen = []
    original = trainer.loss.qvalue_loss
    trainer.loss.qvalue_loss = lambda td: (seen.append(td.get(("next", "agents", "reward")).clone())
                                           or original(td))
    trainer.update()
    expected = np.concatenate([(raw[:B, 0] - raw[:, 0].mean(0)) / raw[:, 0].std(0),
                               (raw[B:2 * B, 1] - raw[:, 1].mean(0)) / raw[:, 1].std(0)])
    np.testing.assert_allclose(seen[0].numpy(), expected, rtol=1e-4, atol=1e-5)
    # the buffer keeps the raw rewards
    kept = trainer.buffer.storage[: len(trainer.buffer)].get(("next", "agents", "reward"))
    assert np.array_equal(kept.numpy(), raw)


class _FixedSampler(ReplicaSampler):
    """Samples the given ``(slot, replica)`` index pair every time."""

    def __init__(self, index):
        super().__init__(replicas=2)
        self.index = index

    def sample(self, storage, batch_size):
        return self.index, {}


@pytest.mark.slow  # trains through the app
@pytest.mark.parametrize("algo", ["damac", "maddpg", "maac", "coma"])
def test_each_replica_starts_and_is_evaluated_as_the_single_run_of_its_seed(tmp_path, algo):
    """Replica r of ``num_seeds=2 seed=5`` evaluates its untrained networks exactly as ``seed=5 + r`` does,
    on the same evaluation episodes."""
    replicas = Trainer(_cfg("train.num_seeds=2", "seed=5", f"algo={algo}"), tmp_path / "pair").evaluate()
    for r, seed in enumerate((5, 6)):
        single = Trainer(_cfg(f"seed={seed}", f"algo={algo}"), tmp_path / f"single{seed}").evaluate()[0]
        assert replicas[r] == single
    assert replicas[0][0]["return"] != replicas[1][0]["return"]


@pytest.mark.slow  # trains through the app
@pytest.mark.parametrize("algo", ["maac", "maddpg", "coma"])
def test_every_method_with_replicas_trains_each_seed(tmp_path, algo):
    """``num_seeds=2`` trains MAAC, MADDPG and COMA end to end: each seed's tables, finite losses, and
    seeds that learn differently."""
    import math

    run(_cfg(f"algo={algo}", "train.episodes=4", "train.num_seeds=2", "seed=0"), tmp_path)
    rows = {seed: read_rows(tmp_path / f"seed{seed}" / "train.csv") for seed in (0, 1)}
    for seed, table in rows.items():
        assert [int(r["episode"]) for r in table] == [1, 2, 3, 4], seed
        losses = [float(r["loss_qvalue"]) for r in table if r["loss_qvalue"] not in ("", "nan")]
        assert losses and all(math.isfinite(v) for v in losses), (seed, losses)
        assert (tmp_path / f"seed{seed}" / "eval.csv").exists()
    assert [r["loss_qvalue"] for r in rows[0]] != [r["loss_qvalue"] for r in rows[1]]


@pytest.mark.slow  # trains through the app
def test_num_seeds_one_is_the_single_run(tmp_path):
    run(_cfg("train.episodes=8"), tmp_path / "default")
    run(_cfg("train.episodes=8", "train.num_seeds=1"), tmp_path / "one")
    for table in ("train.csv", "eval.csv", "eval_episodes.csv"):
        assert read_rows(tmp_path / "one" / table) == read_rows(tmp_path / "default" / table), table
    assert not list((tmp_path / "one").glob("seed*"))


def _files(run_dir: Path) -> dict:
    """Every file but the checkpoint (it holds wall times) and the PNG figures, wall-time columns dropped."""
    files = {}
    for path in sorted(run_dir.rglob("*")):
        if not path.is_file() or path.suffix in (".png", ".pt") or ".hydra" in path.parts:
            continue
        key = path.relative_to(run_dir).as_posix()
        files[key] = read_rows(path) if path.suffix == ".csv" else path.read_bytes()
    return files


@pytest.mark.slow  # trains through the app
def test_replicas_write_a_single_runs_files_the_same_each_time(tmp_path):
    for name in ("first", "second"):
        run(_cfg("train.episodes=8", "train.num_seeds=2", "seed=3"), tmp_path / name)
    first = _files(tmp_path / "first")
    assert first == _files(tmp_path / "second")
    for seed in (3, 4):
        for name in ("train.csv", "eval.csv", "eval_episodes.csv", "config.yaml", "finished.json",
                     "rollout.gif"):
            assert f"seed{seed}/{name}" in first, name
        assert (tmp_path / "first" / f"seed{seed}" / "reward_curve.png").exists()
        assert (tmp_path / "first" / f"seed{seed}" / "heatmaps.png").exists()
        assert len(first[f"seed{seed}/train.csv"]) == 8
        # its seed's single run
        replica_cfg = OmegaConf.load(tmp_path / "first" / f"seed{seed}" / "config.yaml")
        assert (replica_cfg.seed, replica_cfg.train.num_seeds) == (seed, 1)
    assert first["seed3/train.csv"] != first["seed4/train.csv"]


@pytest.mark.slow  # launches the app in a subprocess
def test_num_seeds_resumes_after_kill_9(tmp_path):
    """SIGKILL a two-seed run after its first checkpoint; resumed, both seeds end as the unbroken run's."""
    overrides = [o for o in TINY if not o.startswith(("train.episodes", "train.checkpoint_every"))]
    overrides += ["algo=damac", "train.episodes=24", "train.checkpoint_every=4", "logger=none",
                  "train.num_seeds=2"]
    unbroken = tmp_path / "unbroken"
    run(to_run_config(compose_cfg(overrides)), unbroken)
    victim = tmp_path / "victim"
    table = victim / "seed1" / "train.csv"
    kill_9_after_first_checkpoint(overrides, victim, table)
    assert len(read_rows(table)) < 24
    subprocess.run([sys.executable, "-m", "torchrl_damac.train", f"resume={victim}",
                    f"hydra.run.dir={tmp_path / 'resume_hydra'}"], check=True, stdout=subprocess.DEVNULL)
    for seed in ("seed0", "seed1"):
        for name in ("train.csv", "eval.csv", "eval_episodes.csv"):
            assert read_rows(victim / seed / name) == read_rows(unbroken / seed / name), (seed, name)


@pytest.mark.parametrize("overrides, message", [
    (["train.num_seeds=0"], "config train.num_seeds=0 is not allowed: must be >= 1"),
    (["train.num_seeds=2", "algo=mappo"], "config train.num_seeds=2 is not allowed: seeds side by side are "
                                          "supported for algo.name in ['damac', 'maac', 'coma', 'maddpg'], "
                                          "not 'mappo'"),
    (["train.num_seeds=2", "algo=mappo"], "its centralised value network has no replica dimension): run one "
                                          "process per seed (train.num_seeds=1)"),
])
def test_bad_num_seeds_is_refused_by_name(overrides, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        _cfg(*overrides)


def test_plain_python_construction_refuses_replicas_by_the_same_rule():
    """The same rule and reason as the config check, in the Python arguments' names."""
    with pytest.raises(ValueError, match=re.escape("replicas=2 is not allowed for Mappo (TorchRL's MAPPOLoss "
                                                   "normalises the advantage")) as err:
        build_algorithm(MappoConfig(), N, OBS, A, replicas=2)
    assert "replicas are supported by ['Damac', 'Maac', 'Coma', 'Maddpg']" in str(err.value)
    assert "train.num_seeds" not in str(err.value) and "algo." not in str(err.value)


def test_replicated_networks_refuse_what_would_couple_replicas():
    for config in (DamacConfig, MaddpgConfig, ComaConfig):
        with pytest.raises(ValueError, match="share_params=True is not allowed with replicas=2"):
            build_algorithm(config(share_params=True), N, OBS, A, replicas=2)
    algorithm = build_algorithm(DamacConfig(), N, OBS, A, replicas=2)
    with pytest.raises(ValueError, match="does not split into 2 replicas"):
        algorithm.loss.qvalue_loss(_sample(7))
