"""A trained policy outside the training loop.

* :func:`load_policy` turns a run directory, its ``checkpoint.pt`` or its ``policy.pt`` into the TorchRL
  actor it trained (a ``TensorDictModule`` reading ``("agents", "observation")`` and, where the algorithm's
  actor reads it, ``("agents", "lambda")``; writing ``("agents", "action")``), ready for ``env.rollout`` or
  a ``Collector``;
* :func:`make_run_env` builds the env the run trained on (the scenario and the lambda transform of its
  ``config.yaml``), for any number of parallel episodes;
* :func:`save_policy` writes ``policy.pt``: the actor's parameters and the run's config, a few hundred
  kilobytes where ``checkpoint.pt`` holds the critics, optimisers and (by default) the replay buffer.

::

    from torchrl.envs.utils import ExplorationType, set_exploration_type
    from torchrl_damac.train.builders import scenario_of
    from torchrl_damac.train.policy import load_policy, make_run_env

    policy = load_policy("outputs/bottleneck/damac_beta2.0/seed0/2026-12-18_10-00-00")
    env = make_run_env("outputs/bottleneck/damac_beta2.0/seed0/2026-12-18_10-00-00", num_envs=4)
    with set_exploration_type(ExplorationType.DETERMINISTIC):  # greedy; RANDOM samples the policy
        episodes = env.rollout(scenario_of(env).max_steps, policy, break_when_any_done=False)
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import torch

__all__ = ["POLICY_FILE", "POLICY_FORMAT", "is_policy_file", "load_policy", "make_run_env", "policy_source",
           "run_config", "save_policy"]

#: the policy-only file of a run directory
POLICY_FILE = "policy.pt"
#: ``policy.pt``'s ``format`` entry; a file of another format is refused
POLICY_FORMAT = "torchrl_damac.policy/1"


def run_config(path):
    """The :class:`~torchrl_damac.train.config.RunConfig` of a run directory (its ``config.yaml``), of a
    ``policy.pt`` (the config inside it) or of a ``checkpoint.pt`` (the ``config.yaml`` beside it); as a
    single run (``train.num_seeds=1``)."""
    from omegaconf import OmegaConf

    from .config import to_run_config

    path = Path(path)
    if path.is_file() and is_policy_file(path):
        text = _read_policy_file(path)["config"]
        cfg = to_run_config(OmegaConf.create(text))
    else:  # a run directory, its checkpoint.pt, or a snapshot in its checkpoints/ folder
        run_dir = path if path.is_dir() else path.parent
        if run_dir.name == "checkpoints" and not (run_dir / "config.yaml").is_file():
            run_dir = run_dir.parent
        if not (run_dir / "config.yaml").is_file():
            raise FileNotFoundError(f"{path} is not a run of damac-train: {run_dir} holds no config.yaml")
        cfg = to_run_config(OmegaConf.load(run_dir / "config.yaml"))
    return dataclasses.replace(cfg, train=dataclasses.replace(cfg.train, num_seeds=1), resume=None)


def is_policy_file(path: Path) -> bool:
    """Whether ``path`` names a policy-only file (``policy.pt``, ``checkpoints/best_policy.pt``: a name
    ending in ``policy.pt``) rather than a checkpoint (``checkpoint.pt``, ``checkpoints/episode_<N>.pt``,
    ``checkpoints/best.pt``)."""
    return Path(path).name.endswith(POLICY_FILE)


def _read_policy_file(path: Path) -> dict:
    state = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(state, dict) or state.get("format") != POLICY_FORMAT:
        found = state.get("format") if isinstance(state, dict) else type(state).__name__
        raise ValueError(f"{path} is not a policy file of torchrl_damac (format {found!r}; "
                         f"expected {POLICY_FORMAT!r})")
    return state


def policy_source(path: Path) -> Path:
    """The file a run directory's policy comes from: ``policy.pt``, else ``checkpoint.pt``."""
    if path.is_file():
        return path
    for name in (POLICY_FILE, "checkpoint.pt"):
        if (path / name).is_file():
            return path / name
    if (path.parent / "checkpoint.pt").is_file() and path.name.startswith("seed"):
        raise FileNotFoundError(f"{path} holds no {POLICY_FILE} or checkpoint.pt: it is one seed of a run "
                                f"of train.num_seeds > 1 that has not finished; load_policy("
                                f"'{path.parent / 'checkpoint.pt'}', replica=k) takes seed k's policy "
                                "from the run's checkpoint")
    raise FileNotFoundError(f"{path} holds no {POLICY_FILE} or checkpoint.pt: not a run of damac-train "
                            "that has checkpointed")


def _build_algorithm(cfg, replicas: int = 1):
    """The untrained algorithm of ``cfg`` (its sizes read from the scenario's env, one rollout)."""
    from ..algorithms import build_algorithm
    from .builders import build_env, scenario_of

    env = build_env(cfg, 1, seed=cfg.seed)
    n_obs = env.full_observation_spec_unbatched["agents", "observation"].shape[-1]
    n_actions = env.full_action_spec_unbatched["agents", "action"].space.n
    return build_algorithm(cfg.algo, scenario_of(env).n_agents, n_obs, n_actions, cfg.device,
                           replicas=replicas)


def _replica_slice(replicated: dict, single: dict, replicas: int, replica: int) -> dict:
    """Replica ``replica``'s entries of a state dict of ``replicas`` copies side by side: a tensor whose
    first dimension is ``replicas`` times the single network's holds the copies replica-major."""
    from ..replica_layout import split_replicas

    out = {}
    for key, value in replicated.items():
        one = single[key]
        if torch.is_tensor(value) and value.ndim and value.shape != one.shape \
                and value.shape[0] == replicas * one.shape[0]:
            value = split_replicas(value, replicas)[replica]
        out[key] = value
    return out


def load_policy(path, *, replica: int | None = None, device: str | None = None):
    """The trained actor of a run, as a TorchRL ``TensorDictModule`` in eval mode.

    Args:
        path: a run directory (its ``policy.pt``, else its ``checkpoint.pt``), a ``policy.pt`` (or
            ``checkpoints/best_policy.pt``), a ``checkpoint.pt`` or a snapshot of the checkpoint history
            (``checkpoints/episode_<N>.pt``, ``checkpoints/best.pt``).
        replica: for the ``checkpoint.pt`` of a run of ``train.num_seeds=R > 1``, which seed's policy
            (0 .. R-1, seed ``seed + replica``); each seed's own directory holds its ``policy.pt`` once the
            run has finished.
        device: where the policy runs (default: the run's ``device``).

    Exploration follows TorchRL's ``set_exploration_type``: ``DETERMINISTIC`` takes the argmax action (the
    runs' greedy evaluation), ``RANDOM`` samples the policy's distribution.
    """
    from .checkpoints import read_checkpoint

    source = policy_source(Path(path))
    cfg = run_config(source)
    if device is not None:
        cfg = dataclasses.replace(cfg, device=device)
    algorithm = _build_algorithm(cfg)
    if not is_policy_file(source):
        state = read_checkpoint(source, mmap=True)["loss"]
        single = algorithm.loss.state_dict()  # R seeds side by side: first dimensions R times these
        ratios = {v.shape[0] // single[k].shape[0] for k, v in state.items()
                  if torch.is_tensor(v) and v.ndim and k in single and single[k].ndim
                  and v.shape != single[k].shape and single[k].shape[0]}
        replicas = ratios.pop() if len(ratios) == 1 else 1
        if replicas > 1:
            if replica is None or not 0 <= replica < replicas:
                raise ValueError(f"{source} holds {replicas} seeds side by side (train.num_seeds="
                                 f"{replicas}): replica={replica!r} is not allowed, give replica=0.."
                                 f"{replicas - 1}")
            state = _replica_slice(state, single, replicas, replica)
        elif replica not in (None, 0):
            raise ValueError(f"replica={replica!r} is not allowed: {source} holds one seed")
        algorithm.loss.load_state_dict(state)
    else:
        algorithm.actor.load_state_dict(_read_policy_file(source)["actor"])
    return algorithm.actor.eval()


def save_policy(actor, cfg, path) -> Path:
    """``policy.pt`` at ``path``: ``actor``'s parameters (one seed's: ``cfg`` with ``train.num_seeds=1``)
    and ``cfg`` as yaml, written atomically. :func:`load_policy` reads it back."""
    from omegaconf import OmegaConf

    path = Path(path)
    config = OmegaConf.to_yaml(OmegaConf.structured(cfg))
    state = {"format": POLICY_FORMAT, "config": config,
             "actor": {k: v.detach().cpu().clone() for k, v in actor.state_dict().items()}}
    tmp = path.with_name(f".{path.name}.partial")
    torch.save(state, tmp)
    tmp.replace(path)
    return path


def make_run_env(path, num_envs: int = 1, seed: int | None = None, **env_overrides):
    """The env a run trained on (its scenario and lambda transform) with ``num_envs`` parallel episodes.

    Args:
        path: a run directory, ``policy.pt`` or ``checkpoint.pt``.
        seed: the env's seed (default: the run's evaluation seed, ``train.eval_seed``).
        env_overrides: ``env.*`` settings to change, e.g. ``max_steps=500`` (a variant of the scenario).
    """
    from .builders import build_env

    cfg = run_config(path)
    if env_overrides:
        known = {f.name for f in dataclasses.fields(cfg.env)}
        unknown = sorted(set(env_overrides) - known)
        if unknown:
            raise ValueError(f"env setting(s) {unknown} do not exist; the env settings are {sorted(known)}")
        cfg = dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, **env_overrides)).validate()
    return build_env(cfg, num_envs, seed=cfg.train.eval_seed if seed is None else seed)
