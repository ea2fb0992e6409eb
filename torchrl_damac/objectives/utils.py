"""Helpers shared by the multi-agent losses: shapes, reward and done flags, the TD(0) target, running a
network with a parameter set, and a soft target update with one fused kernel."""
from __future__ import annotations

import contextlib

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import unravel_key
from torchrl.objectives import SoftUpdate
from torchrl.objectives.utils import ValueEstimators, dispatch_value_estimator

__all__ = ["ForeachSoftUpdate", "expand_to_agents", "make_td0_estimator", "next_entries", "next_reward",
           "params_in_module", "reward_and_flags", "td0_target"]


def params_in_module(params: TensorDictBase, module: torch.nn.Module, leaves_cache: dict | None = None):
    """A context in which ``module`` computes with ``params``: ``params.to_module(module)``, or nothing at all
    when ``params`` already are the module's own tensors.

    TorchRL's ``convert_to_functional`` keeps a loss's current parameters as the network's own (the same
    ``nn.Parameter`` objects), so swapping them in and out again changes nothing but costs a TensorDict
    walk, a clone and a module attribute write per leaf (about a millisecond per call on a CPU). Target
    parameters, and parameters that are not the module's, are swapped as usual. ``leaves_cache`` (a dict
    the caller owns and empties when it moves or replaces its parameters) keeps each ``params``' leaves.
    """
    if leaves_cache is None:
        leaves = list(params.values(True, True))
    else:
        leaves = leaves_cache.get(id(params))
        if leaves is None:
            leaves = leaves_cache[id(params)] = list(params.values(True, True))
    own = list(module.parameters())
    if len(leaves) == len(own) and all(a is b for a, b in zip(leaves, own)):  # same objects, same order
        return contextlib.nullcontext()
    return params.to_module(module, preserve_module_state=False)


class ForeachSoftUpdate(SoftUpdate):
    """TorchRL's :class:`~torchrl.objectives.SoftUpdate` (same arguments, same arithmetic:
    ``target.lerp_(source, tau)``) with every target of the loss moved by one ``torch._foreach_lerp_``
    over cached tensor lists.

    The stock ``step`` rebuilds ``.data`` views of each parameter TensorDict on every call (a few
    milliseconds per update at the paper's sizes on a CPU). The lists are read once, at the first
    ``step``, from the loss's parameter TensorDicts, whose leaves keep their identity through
    ``load_state_dict`` and device or dtype moves of the loss; :meth:`refresh` re-reads them.
    """

    _lists = None

    def refresh(self) -> None:
        """Read the (target, source) tensor lists again (after replacing a loss's parameter TensorDicts)."""
        self._lists = None

    def step(self) -> None:
        if not self.initialized:
            raise Exception(f"{type(self).__name__} must be initialized (`{type(self).__name__}.init_()`) "
                            "before calling step()")
        if self._lists is None:
            targets, sources = [], []
            for name in self._target_names:
                getattr(self.loss_module, name)
            for key, source in self._sources.items():
                target = self._targets.get(f"target_{key}")
                for leaf_key, leaf in source.items(True, True):  # the tensors themselves, not .data aliases:
                    targets.append(target.get(leaf_key))  # a device or dtype move reassigns their .data
                    sources.append(leaf)
            if any(t.requires_grad for t in targets):
                raise RuntimeError("the target parameter is part of a graph.")
            self._lists = (targets, sources)
        with torch.no_grad():
            torch._foreach_lerp_(*self._lists, 1 - self.eps)


def expand_to_agents(flag: torch.Tensor, shape: torch.Size, name: str = "flag") -> torch.Tensor:
    """Broadcast a team-level entry ``[*B, 1]`` to the agents' reward shape ``[*B, n, 1]``.

    Environments report done/terminated once per environment (root ``[*B, 1]``) while rewards and
    values are per agent (``[*B, n, 1]``). A per-agent entry that already has ``shape`` is returned
    as it is, so a loss accepts both layouts and needs no postproc.

    Args:
        flag: ``[*B, 1]`` (team level) or ``[*B, n, 1]`` (per agent).
        shape: the per-agent target shape ``[*B, n, 1]``.
        name: what ``flag`` is, for the error message.

    Returns:
        ``flag`` expanded (a view, no copy) to ``shape``.
    """
    shape = torch.Size(shape)
    if flag.shape == shape:
        return flag
    batch, n = shape[:-2], shape[-2]
    if flag.shape == (*batch, 1):
        return flag.unsqueeze(-2).expand(shape)
    raise ValueError(
        f"{name} must have shape {list((*batch, 1))} (one per environment) or {list(shape)} (one per agent), "
        f"got {list(flag.shape)} (n_agents = {n})"
    )


def next_reward(tensordict: TensorDictBase, keys, loss_name: str) -> torch.Tensor:
    """The reward under ``("next", keys.reward)``, or a ``KeyError`` naming that key and ``set_keys``."""
    reward = tensordict.get(("next", keys.reward), None)
    if reward is None:
        raise KeyError(
            f"{loss_name} needs the per-agent reward [*B, n, 1] under {unravel_key(('next', keys.reward))}, "
            "which the batch lacks; point loss.set_keys(reward=...) at the batch's reward key (read under "
            "'next')"
        )
    return reward


def reward_and_flags(tensordict: TensorDictBase, keys, loss_name: str):
    """``r_i`` ``[*B, n, 1]`` and done/terminated expanded from ``[*B, 1]`` to ``[*B, n, 1]``, read under
    ``"next"`` at ``keys.reward``, ``keys.done`` (optional: ``terminated`` when absent) and
    ``keys.terminated``."""
    reward = next_reward(tensordict, keys, loss_name)
    terminated = tensordict.get(("next", keys.terminated), None)
    if terminated is None:
        raise KeyError(
            f"{loss_name} needs {unravel_key(('next', keys.terminated))}: only 'terminated' stops the "
            "bootstrap (a time limit must bootstrap); point set_keys(terminated=...) at it"
        )
    terminated = expand_to_agents(terminated, reward.shape, "terminated")
    done = tensordict.get(("next", keys.done), None)
    done = terminated if done is None else expand_to_agents(done, reward.shape, "done")
    return reward, done, terminated


def next_entries(tensordict: TensorDictBase, in_keys, loss_name: str) -> TensorDictBase:
    """``tensordict["next"]``, after checking that it holds every key of ``in_keys`` (what a loss's networks
    read at the next step); a missing one is a ``KeyError`` naming the full key, ``("next", ...)``."""
    next_td = tensordict.get("next", None)
    for key in in_keys:
        if next_td is None or next_td.get(key, None) is None:
            raise KeyError(
                f"{loss_name} needs {unravel_key(('next', key))} in the batch, which lacks it: its networks "
                f"read {unravel_key(key)} at the next step too (collected transitions hold it under 'next')"
            )
    return next_td


def td0_target(loss, reward: torch.Tensor, done: torch.Tensor, terminated: torch.Tensor,
               next_value: torch.Tensor) -> torch.Tensor:
    """``y = reward + gamma (1 - terminated) next_value`` ``[*B, n, 1]`` through ``loss.value_estimator``
    (TorchRL's TD(0)), detached."""
    keys = loss.tensor_keys
    estimator_td = TensorDict(batch_size=reward.shape[:-2], device=reward.device)
    estimator_td.set(("next", keys.reward), reward)
    estimator_td.set(("next", keys.done), done)
    estimator_td.set(("next", keys.terminated), terminated)
    return loss.value_estimator.value_estimate(estimator_td, next_value=next_value).detach()


def make_td0_estimator(loss, value_type, hyperparams: dict, supported=(ValueEstimators.TD0,)):
    """The body of a loss's ``make_value_estimator`` for a target computed by :func:`td0_target`."""
    value_type, hp = loss._prepare_value_estimator_kwargs(value_type, **hyperparams)
    if value_type is None:
        return loss
    keys = loss.tensor_keys
    dispatch_value_estimator(loss, value_type, supported=supported,
                             tensor_keys={"reward": keys.reward, "done": keys.done,
                                          "terminated": keys.terminated},
                             value_network=None, **hp)
    return loss
