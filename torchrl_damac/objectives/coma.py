"""COMA (Foerster et al., "Counterfactual Multi-Agent Policy Gradients", AAAI 2018) as a TorchRL loss.

Notation (one batch of whole trajectories ``[*E, T]``; ``n`` agents, ``A`` actions):

* ``o_t``, ``u_t``: all agents' observations ``("agents", "observation")`` ``[*E, T, n, o]`` and the
  actions *taken*, int64 ``("agents", "action")`` ``[*E, T, n]``.
* ``pi_i``: the policy that acted, read from the actor's ``("agents", "logits")`` (normalised inside);
  for pymarl's exploration these are the logits of the epsilon-mixed policy
  ``(1 - eps) softmax + eps / A`` (:func:`~torchrl_damac.modules.make_actor` with ``epsilon``), which
  enters ``log pi`` too, as in pymarl.
* ``Q_i(o, (., u_-i))``: the counterfactual critic's row i, ``("agents", "action_value")`` ``[*, n, A]``
  (:func:`~torchrl_damac.modules.make_critic`, the same contract as DAMAC's).

**Critic target: TD(lambda) at the next taken action.** With ``q_t = Q_target_i(o_t, u_t)[u_t^i]`` from
the target critic,

.. math::
    G_t = r_t + \\gamma (1 - \\text{term}_t) \\big[(1 - \\lambda) q_{t+1} + \\lambda G_{t+1}\\big],

computed by TorchRL's ``td_lambda_return_estimate``. The recursion stops at a ``done`` step and at the
batch's last step. There the next taken action does not exist, so the bootstrap is the target critic's
value of ``o_{t+1}`` under the current policy, ``sum_u pi_i(u | o'_i) Q_target_i(o', (u, u'_-i))``
with ``u'_-i ~ pi(o')`` (exact over the agent's own action): a time limit (``truncated``) bootstraps,
only ``terminated`` zeroes it. pymarl's ``build_td_lambda_targets`` instead starts the recursion
from the value at the last *stored* step and so treats a truncated episode's end as if it continued
from itself (its issue #109).

**Critic loss.** ``loss_qvalue = mean_batch sum_i (Q_i(o_t, u_t)[u_t^i] - G_t)^2``.

**Actor.** With the current critic held fixed, at the taken actions,
``A_i = Q_i(o, u)[u_i] - sum_u' pi_i(u' | o_i) Q_i(o, (u', u_-i))`` and
``loss_actor = -mean_{batch, i}[sg(A_i) log pi_i(u_i | o_i)] - c_H mean H(pi_i)``.

On-policy use: compute the targets with :meth:`compute_value_target` on the collected ``[*E, T]``
batch (it writes ``("agents", "value_target")``), then call the losses on it or on flat minibatches.
TorchRL's main branch has a ``COMALoss`` too (pytorch/rl#4151, not in 0.14.1): it reads one-hot
actions, keeps the n-step target and soft target updates; this one keeps pymarl's TD(lambda).
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from tensordict.nn import ProbabilisticTensorDictSequential, TensorDictModule, dispatch
from tensordict.utils import NestedKey, unravel_key
from torchrl.objectives import LossModule
from torchrl.objectives.utils import ValueEstimators
from torchrl.objectives.value.functional import td_lambda_return_estimate

from .damac import _check_coeff, sample_categorical
from .utils import next_entries, reward_and_flags

__all__ = ["COMALoss"]


class COMALoss(LossModule):
    """The COMA loss: TD(lambda) critic at the taken actions, counterfactual-baseline policy gradient.

    Args:
        actor_network: a probabilistic actor writing ``("agents", "logits")`` (its ``module[0]``,
            the logits module, is what the loss runs).
        qvalue_network: the counterfactual critic (``action_value`` ``[*B, n, A]``).

    Keyword Args:
        gamma: discount (0.99). lmbda: the TD(lambda) weight (0.8 in pymarl).
        entropy_coeff: entropy bonus ``c_H >= 0`` (0 in pymarl, 0.001 in epymarl).
        reduction: ``"mean"`` (default) over the batch, or ``"none"``: the per-sample losses ``[*B]``.

    The target critic (``target_qvalue_network_params``) is moved by the caller: pymarl copies the critic
    into it every 200 critic steps; :class:`~torchrl_damac.algorithms.Coma` copies it right after critic
    steps K, 2K, 3K, ... (K = ``target_update_interval``, 200 by default) by calling
    ``torchrl.objectives.HardUpdate(loss, value_network_update_interval=0)``, which copies on every call,
    only at those steps.
    """

    @dataclass
    class _AcceptedKeys:
        """Where the loss reads its inputs (``set_keys(name=key)`` remaps them).

        Attributes:
            action: int64 ``[*B, n]``. Defaults to ``("agents", "action")``.
            logits: the actor's output ``[*B, n, A]``. Defaults to ``("agents", "logits")``.
            action_value: the critic's output ``[*B, n, A]``. Defaults to ``("agents", "action_value")``.
            value_target: ``G_t`` ``[*B, n, 1]`` (written by :meth:`compute_value_target`).
                Defaults to ``("agents", "value_target")``.
            reward: under ``"next"``, ``[*B, n, 1]``. Defaults to ``("agents", "reward")``.
            done, terminated: under ``"next"``, ``[*B, 1]`` or ``[*B, n, 1]``. Default to ``"done"``,
                ``"terminated"``.
        """

        action: NestedKey = ("agents", "action")
        logits: NestedKey = ("agents", "logits")
        action_value: NestedKey = ("agents", "action_value")
        value_target: NestedKey = ("agents", "value_target")
        reward: NestedKey = ("agents", "reward")
        done: NestedKey = "done"
        terminated: NestedKey = "terminated"

    default_keys = _AcceptedKeys
    tensor_keys: _AcceptedKeys
    out_keys = ["loss_actor", "loss_qvalue", "td_error", "advantage", "entropy"]

    actor_network: TensorDictModule
    actor_network_params: TensorDictParams
    target_actor_network_params: TensorDictParams  # unused: COMA has no target policy
    qvalue_network: TensorDictModule
    qvalue_network_params: TensorDictParams
    target_qvalue_network_params: TensorDictParams

    def __init__(self, actor_network: ProbabilisticTensorDictSequential, qvalue_network: TensorDictModule, *,
                 gamma: float = 0.99, lmbda: float = 0.8, entropy_coeff: float = 0.0,
                 reduction: str = "mean"):
        _check_coeff("entropy_coeff", entropy_coeff)
        if reduction not in ("mean", "none"):
            raise ValueError(f"reduction must be 'mean' or 'none', got {reduction!r}")
        for name, value in (("gamma", gamma), ("lmbda", lmbda)):
            if not 0 <= value <= 1:
                raise ValueError(f"{name} must be in [0, 1], got {value!r}")
        super().__init__()
        self.gamma, self.lmbda = float(gamma), float(lmbda)
        self.entropy_coeff = float(entropy_coeff)
        self.reduction = reduction
        logits_module = actor_network.module[0] if hasattr(actor_network, "get_dist") else actor_network
        self.convert_to_functional(logits_module, "actor_network", create_target_params=False)
        self.convert_to_functional(qvalue_network, "qvalue_network", create_target_params=True)

    @property
    def in_keys(self):
        keys = self.tensor_keys
        obs = [k for k in (*self.actor_network.in_keys, *self.qvalue_network.in_keys) if k != keys.action]
        nested = [unravel_key(("next", k)) for k in (*obs, keys.reward, keys.done, keys.terminated)]
        return list(dict.fromkeys([*obs, keys.action, *nested]))

    def make_value_estimator(self, value_type=None, **hyperparams):
        """``make_value_estimator(gamma=..., lmbda=...)``: TD(lambda) is the only target COMA uses."""
        if value_type not in (None, ValueEstimators.TDLambda):
            raise NotImplementedError(f"COMALoss uses TD(lambda) targets, got value_type={value_type!r}")
        self.gamma = float(hyperparams.get("gamma", self.gamma))
        self.lmbda = float(hyperparams.get("lmbda", self.lmbda))
        return self

    # ----------------------------------------------------------------- helpers
    def _log_pi(self, td: TensorDictBase) -> torch.Tensor:
        """``log pi`` ``[*B, n, A]`` of the current policy."""
        with self.actor_network_params.to_module(self.actor_network, preserve_module_state=False):
            logits = self.actor_network(td.select(*self.actor_network.in_keys, strict=False)).get(
                self.tensor_keys.logits)
        return torch.log_softmax(logits, -1)

    def _q(self, td: TensorDictBase, action: torch.Tensor, params) -> torch.Tensor:
        """``Q_i(o, (., u_-i))`` ``[*B, n, A]`` for actions ``[*B, n]``."""
        critic_td = td.select(*[k for k in self.qvalue_network.in_keys if k != self.tensor_keys.action],
                              strict=False)
        critic_td.set(self.tensor_keys.action, action)
        with params.to_module(self.qvalue_network, preserve_module_state=False):
            return self.qvalue_network(critic_td).get(self.tensor_keys.action_value)

    @staticmethod
    def _at(values: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """``values[..., u]`` ``[*B, n, 1]`` at actions ``[*B, n]``."""
        return values.gather(-1, action.long().unsqueeze(-1))

    # ------------------------------------------------------------------ targets
    @torch.no_grad()
    def compute_value_target(self, tensordict: TensorDictBase) -> torch.Tensor:
        """TD(lambda) targets ``G_t`` ``[*E, T, n, 1]`` of a batch of trajectories ``[*E, T]`` (time last),
        written to ``tensor_keys.value_target`` and returned."""
        keys = self.tensor_keys
        if tensordict.ndim < 1:
            raise ValueError("compute_value_target needs a batch of trajectories [*E, T] (time last)")
        reward, done, terminated = reward_and_flags(tensordict, keys, "COMALoss")  # [*E, T, n, 1]
        action = tensordict.get(keys.action)
        q_taken = self._at(self._q(tensordict, action, self.target_qvalue_network_params), action)  # q_t
        next_td = next_entries(tensordict, [*self.actor_network.in_keys, *(
            k for k in self.qvalue_network.in_keys if k != keys.action)], "COMALoss")
        pi_next = self._log_pi(next_td).exp()  # [*E, T, n, A]
        next_action = sample_categorical(pi_next)
        next_q = self._q(next_td, next_action, self.target_qvalue_network_params)
        bootstrap = (pi_next * next_q).sum(-1, keepdim=True)  # V(o_{t+1}) under the current policy
        # q_{t+1} inside a trajectory; the bootstrap where it ends (done) and at the batch's last step
        next_value = torch.cat((q_taken[..., 1:, :, :], bootstrap[..., -1:, :, :]), dim=-3)
        next_value = torch.where(done, bootstrap, next_value)
        target = td_lambda_return_estimate(self.gamma, self.lmbda, next_value, reward, done, terminated,
                                           time_dim=-3)
        tensordict.set(keys.value_target, target)
        return target

    # ------------------------------------------------------------------- losses
    def qvalue_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        keys = self.tensor_keys
        target = tensordict.get(keys.value_target, None)
        if target is None:
            raise KeyError(f"COMALoss needs {keys.value_target!r}: call compute_value_target on the "
                           "[*E, T] batch of trajectories first")
        action = tensordict.get(keys.action)
        q = self._at(self._q(tensordict, action, self.qvalue_network_params), action)  # [*B, n, 1]
        td_error = q - target
        per_sample = td_error.pow(2).sum((-2, -1))  # [*B]
        loss = per_sample if self.reduction == "none" else per_sample.mean()
        return loss, {"td_error": td_error.detach(), "q": q.detach(), "target": target}

    def actor_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        action = tensordict.get(self.tensor_keys.action)
        log_pi = self._log_pi(tensordict)  # [*B, n, A]
        pi = log_pi.exp()
        with torch.no_grad():
            q = self._q(tensordict, action, self.qvalue_network_params)  # [*B, n, A]
            advantage = self._at(q, action) - (pi.detach() * q).sum(-1, keepdim=True)  # [*B, n, 1]
        entropy = -(pi * log_pi).sum(-1)  # [*B, n]
        per_sample = (-(advantage.squeeze(-1) * self._at(log_pi, action).squeeze(-1)).mean(-1)
                      - self.entropy_coeff * entropy.mean(-1))
        loss = per_sample if self.reduction == "none" else per_sample.mean()
        return loss, {"advantage": advantage, "entropy": entropy.detach()}

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if tensordict.get(self.tensor_keys.value_target, None) is None:
            self.compute_value_target(tensordict)
        loss_qvalue, critic_meta = self.qvalue_loss(tensordict)
        loss_actor, actor_meta = self.actor_loss(tensordict)
        return TensorDict({"loss_actor": loss_actor, "loss_qvalue": loss_qvalue,
                           "td_error": critic_meta["td_error"].abs().mean(),
                           "advantage": actor_meta["advantage"].mean(),
                           "entropy": actor_meta["entropy"].mean()}, batch_size=[])
