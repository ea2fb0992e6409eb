"""COMA's hard target copy (torchrl_damac/algorithms/coma.py): the target critic is the critic as it was
right after critic step K, 2K, 3K, ... (K = ``target_update_interval``), and a run saved and resumed the
way the Trainer does it copies at the same critic steps as the unbroken run.

The copy schedule is checked against an independent record: a snapshot of the critic's parameters taken
after every critic step, not TorchRL's ``HardUpdate`` counter."""
from __future__ import annotations

import torch
from tensordict import TensorDict

from torchrl_damac.algorithms import Coma, ComaConfig
from torchrl_damac.train.checkpoints import read_checkpoint, write_checkpoint

N, OBS_DIM, A = 3, 5, 4  # agents, observation size, actions
E, T = 2, 6  # whole episodes per batch, steps per episode
K = 3  # target_update_interval
MINIBATCHES = 2  # critic steps per update: copies fall inside updates (step 3) and at their ends (step 6)


def _config() -> ComaConfig:
    return ComaConfig(hidden=8, critic_minibatches=MINIBATCHES, target_update_interval=K,
                      epsilon_anneal_steps=1000)


def _coma(seed: int) -> Coma:
    torch.manual_seed(seed)
    return Coma(_config(), N, OBS_DIM, A)


def _batch(seed: int) -> TensorDict:
    """A fresh on-policy batch ``[E, T]`` of random transitions with the keys COMALoss reads (episode 0
    truncated at its last step, episode 1 terminated there)."""
    g = torch.Generator().manual_seed(seed)
    done = torch.zeros(E, T, 1, dtype=torch.bool)
    done[:, -1] = True
    terminated = torch.zeros_like(done)
    terminated[1, -1] = True
    agents = lambda **x: TensorDict({"observation": torch.randn(E, T, N, OBS_DIM, generator=g), **x},  # noqa: E731
                                    [E, T, N])
    return TensorDict({
        "agents": agents(action=torch.randint(A, (E, T, N), generator=g)),
        "next": TensorDict({"agents": agents(reward=torch.randn(E, T, N, 1, generator=g)),
                            "done": done, "terminated": terminated, "truncated": done & ~terminated}, [E, T]),
    }, [E, T])


def _update(algo: Coma, k: int) -> None:
    """Update number ``k`` of a run (0-based) on its own batch and random numbers, as the Trainer calls it."""
    algo.set_env_steps(k * E * T)
    torch.manual_seed(1000 + k)  # minibatch permutations, the target's sampled next actions
    algo.update(_batch(k))


def _leaves(params) -> dict:
    return {key: value.detach().clone() for key, value in params.items(True, True)}


def _critic(algo: Coma) -> dict:
    return _leaves(algo.loss.qvalue_network_params)


def _target(algo: Coma) -> dict:
    return _leaves(algo.loss.target_qvalue_network_params)


def _same(a: dict, b: dict) -> bool:
    assert a.keys() == b.keys()
    return all(torch.equal(a[key], b[key]) for key in a)


def test_the_target_is_the_critic_copied_at_every_kth_critic_step():
    """After every critic step s the target critic equals the critic as it was after step ``K * (s // K)``
    (the initial critic for s < K), and for s not a multiple of K it differs from the current critic."""
    algo = _coma(0)
    record = [_critic(algo)]  # record[s]: the critic after critic step s (record[0]: as built)
    checked = []
    step = algo._step

    def check():
        s = len(record) - 1  # critic steps taken so far
        assert algo.critic_steps == s
        assert _same(_target(algo), record[K * (s // K)]), f"after critic step {s}"
        if s % K:
            assert not _same(_target(algo), _critic(algo)), f"after critic step {s}"
        checked.append(s)

    def recording_step(optimiser, *args, **kwargs):
        # entered before each critic step and before the policy step: the previous critic step and its
        # target copy (if any) are done by then
        if len(record) - 1 < algo.critic_steps:
            record.append(_critic(algo))
        check()
        return step(optimiser, *args, **kwargs)

    algo._step = recording_step
    for k in range(5):  # 10 critic steps: copies after steps 3, 6, 9
        _update(algo, k)
    check()  # after the last update's policy step (which does not move the critic)
    assert algo.critic_steps == 5 * MINIBATCHES
    assert sorted(set(checked)) == list(range(5 * MINIBATCHES + 1))


def _save_and_reload(algo: Coma, path) -> Coma:
    """The Trainer's checkpoint round trip (save_checkpoint / load_checkpoint), into a freshly built Coma
    with other initial networks."""
    state = algo.state_dict()
    write_checkpoint({"loss": state["loss"], "optimisers": state["optimisers"], "algorithm": state["extra"]},
                     path / "checkpoint.pt")
    saved = read_checkpoint(path)
    resumed = _coma(7)
    resumed.load_state_dict({"loss": saved["loss"], "optimisers": saved["optimisers"],
                             "extra": saved.get("algorithm")})
    return resumed


def test_resume_copies_at_the_unbroken_runs_critic_steps(tmp_path):
    """U = 4 updates unbroken against u = 2, save, load into a fresh Coma, 2 more: critic, target critic
    (and the rest of the loss state) equal bit for bit. With 2 critic steps an update and K = 3 the copies
    fall at critic steps 3 and 6, one before and one after the save (step 4); a copy schedule counted by
    anything the checkpoint does not keep would skip or move the one at step 6."""
    U, u = 4, 2
    unbroken = _coma(0)
    for k in range(U):
        _update(unbroken, k)
    first = _coma(0)
    for k in range(u):
        _update(first, k)
    resumed = _save_and_reload(first, tmp_path)
    assert resumed.critic_steps == u * MINIBATCHES
    for k in range(u, U):
        _update(resumed, k)
    assert resumed.critic_steps == unbroken.critic_steps == U * MINIBATCHES
    assert _same(_critic(resumed), _critic(unbroken))
    assert _same(_target(resumed), _target(unbroken))
    want, got = unbroken.loss.state_dict(), resumed.loss.state_dict()
    assert want.keys() == got.keys() and all(torch.equal(want[key], got[key]) for key in want)
    # the copies happened: the target is neither the initial critic nor the final one
    assert not _same(_target(unbroken), _target(_coma(0)))
    assert not _same(_target(unbroken), _critic(unbroken))
