"""Discrete MADDPG (Lowe et al., NeurIPS 2017) as a TorchRL loss, as maddpg-pytorch runs it on MPE.

Notation (one flat replay-buffer batch ``[*B]``; ``n`` agents, ``A`` actions):

* ``o``: all agents' observations ``("agents", "observation")`` ``[*B, n, o_dim]``; ``o'`` under ``"next"``.
* ``u``: the buffer's actions, int64 ``("agents", "action")`` ``[*B, n]``; ``1h(u)`` their one-hots.
* the actor writes raw logits ``("agents", "logits")`` ``[*B, n, A]``.
* the critic reads ``o`` and a *joint action per agent row*, ``("agents", "joint_action")`` float
  ``[*B, n, n*A]`` (row i = the one-hot actions of all agents that agent i's critic is asked about),
  and writes ``Q_i`` as ``("agents", "state_action_value")`` ``[*B, n, 1]``
  (:func:`~torchrl_damac.modules.make_maddpg_critic`).

**Critic.** ``y_i = r_i + gamma (1 - terminated) Q_target_i(o', 1h(argmax pi_target(o')))`` (the target
policies' greedy actions, as maddpg-pytorch's ``onehot_from_logits``); ``loss_qvalue = mean_batch sum_i
(Q_i(o, 1h(u)) - y_i)^2``.

**Actor.** Agent i's action is a straight-through Gumbel-softmax sample of its current policy
(temperature 1, one-hot forward, softmax gradient backward); every other agent j takes its *current*
policy's greedy action (not the buffer's); ``loss_actor = mean_i [-Q_i(o, (a_i, a_-i)) + c mean(logits_i^2)]``
with the critic held fixed (``c = 1e-3``, maddpg-pytorch's regulariser). The reference's gradient
clipping (0.5) and tau (0.01) belong to the optimiser and ``SoftUpdate``.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from tensordict.nn import TensorDictModule, dispatch
from tensordict.utils import NestedKey, unravel_key
from torchrl.objectives import LossModule
from torchrl.objectives.utils import ValueEstimators

from .damac import _check_coeff
from .utils import make_td0_estimator, next_entries, reward_and_flags, td0_target

__all__ = ["MADDPGLoss", "straight_through_gumbel"]


def straight_through_gumbel(logits: torch.Tensor, temperature: float = 1.0) -> torch.Tensor:
    """A one-hot sample ``[*S, A]`` of ``Categorical(logits)`` whose gradient is the Gumbel-softmax's
    (``torch.nn.functional.gumbel_softmax(hard=True)``)."""
    return F.gumbel_softmax(logits, tau=temperature, hard=True)


def _greedy_one_hot(logits: torch.Tensor) -> torch.Tensor:
    """``1h(argmax logits)`` ``[*S, A]`` (no gradient)."""
    return F.one_hot(logits.argmax(-1), logits.shape[-1]).to(logits.dtype)


class MADDPGLoss(LossModule):
    """Discrete MADDPG: per-agent centralised critics on all observations and all one-hot actions.

    Args:
        actor_network: reads ``("agents", "observation")``, writes raw logits ``("agents", "logits")``
            ``[*B, n, A]`` (e.g. the first module of :func:`~torchrl_damac.modules.make_actor`).
        qvalue_network: reads ``("agents", "observation")`` and ``("agents", "joint_action")``
            ``[*B, n, n*A]``, writes ``("agents", "state_action_value")`` ``[*B, n, 1]``.

    Keyword Args:
        logits_reg_coeff: weight of ``mean(logits^2)`` in the actor loss (1e-3 in the reference).
        temperature: the Gumbel-softmax temperature (1 in the reference).
        reduction: ``"mean"`` (default), ``"sum"`` or ``"none"`` (per-sample losses ``[*B]``) over the batch.

    Outputs (``forward``): ``loss_actor``, ``loss_qvalue`` and the detached diagnostics ``td_error``
    (mean ``|Q - y|``), ``q_mean``, ``target_mean`` and ``entropy`` (of ``softmax(logits_i)``, the policy
    that the Gumbel samples are drawn from).
    """

    @dataclass
    class _AcceptedKeys:
        """Where the loss reads its inputs (``set_keys(name=key)`` remaps them).

        Attributes:
            action: int64 ``[*B, n]``. Defaults to ``("agents", "action")``.
            logits: the actor's output ``[*B, n, A]``. Defaults to ``("agents", "logits")``.
            joint_action: the critic's action input ``[*B, n, n*A]``. Defaults to
                ``("agents", "joint_action")``.
            state_action_value: the critic's output ``[*B, n, 1]``. Defaults to
                ``("agents", "state_action_value")``.
            reward: under ``"next"``, ``[*B, n, 1]``. Defaults to ``("agents", "reward")``.
            done, terminated: under ``"next"``, ``[*B, 1]`` or ``[*B, n, 1]``; only ``terminated`` stops
                the bootstrap. Default to ``"done"`` and ``"terminated"``.
        """

        action: NestedKey = ("agents", "action")
        logits: NestedKey = ("agents", "logits")
        joint_action: NestedKey = ("agents", "joint_action")
        state_action_value: NestedKey = ("agents", "state_action_value")
        reward: NestedKey = ("agents", "reward")
        done: NestedKey = "done"
        terminated: NestedKey = "terminated"

    default_keys = _AcceptedKeys
    tensor_keys: _AcceptedKeys
    default_value_estimator = ValueEstimators.TD0
    out_keys = ["loss_actor", "loss_qvalue", "td_error", "q_mean", "target_mean", "entropy"]

    actor_network: TensorDictModule
    actor_network_params: TensorDictParams
    target_actor_network_params: TensorDictParams
    qvalue_network: TensorDictModule
    qvalue_network_params: TensorDictParams
    target_qvalue_network_params: TensorDictParams

    def __init__(self, actor_network: TensorDictModule, qvalue_network: TensorDictModule, *,
                 logits_reg_coeff: float = 1e-3, temperature: float = 1.0, reduction: str = "mean"):
        _check_coeff("logits_reg_coeff", logits_reg_coeff)
        if not temperature > 0:
            raise ValueError(f"temperature must be > 0, got {temperature!r}")
        if reduction not in ("mean", "sum", "none"):
            raise ValueError(f"reduction must be 'mean', 'sum' or 'none', got {reduction!r}")
        super().__init__()
        self.reduction = reduction
        self.logits_reg_coeff = float(logits_reg_coeff)
        self.temperature = float(temperature)
        self.convert_to_functional(actor_network, "actor_network", create_target_params=True)
        self.convert_to_functional(qvalue_network, "qvalue_network", create_target_params=True)

    @property
    def in_keys(self):
        """What a batch must hold: observations (root and ``"next"``), actions, rewards and flags."""
        keys = self.tensor_keys
        obs = [k for k in (*self.actor_network.in_keys, *self.qvalue_network.in_keys)
               if k != keys.joint_action]
        nested = [unravel_key(("next", k)) for k in (*obs, keys.reward, keys.done, keys.terminated)]
        return list(dict.fromkeys([*obs, keys.action, *nested]))

    def make_value_estimator(self, value_type: ValueEstimators | None = None, **hyperparams):
        """TD(0), the target of the reference: ``make_value_estimator(gamma=0.95)``."""
        return make_td0_estimator(self, value_type, hyperparams)

    # ----------------------------------------------------------------- helpers
    def _logits(self, td: TensorDictBase, params) -> torch.Tensor:
        with params.to_module(self.actor_network, preserve_module_state=False):
            return self.actor_network(td.select(*self.actor_network.in_keys, strict=False)).get(
                self.tensor_keys.logits)

    def _q(self, td: TensorDictBase, joint_action: torch.Tensor, params) -> torch.Tensor:
        """``Q_i`` ``[*B, n, 1]`` for row-wise joint actions ``[*B, n, n*A]``."""
        critic_td = td.select(*[k for k in self.qvalue_network.in_keys if k != self.tensor_keys.joint_action],
                              strict=False)
        critic_td.set(self.tensor_keys.joint_action, joint_action)
        with params.to_module(self.qvalue_network, preserve_module_state=False):
            return self.qvalue_network(critic_td).get(self.tensor_keys.state_action_value)

    @staticmethod
    def _same_for_every_row(one_hot: torch.Tensor) -> torch.Tensor:
        """``[*B, n, A] -> [*B, n, n*A]``: every agent's critic is asked about the same joint action."""
        *batch, n, A = one_hot.shape
        return one_hot.reshape(*batch, 1, n * A).expand(*batch, n, n * A)

    # ------------------------------------------------------------------ losses
    def qvalue_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        keys = self.tensor_keys
        reward, done, terminated = reward_and_flags(tensordict, keys, "MADDPGLoss")  # [*B, n, 1] each
        next_td = next_entries(tensordict, [*self.actor_network.in_keys, *(
            k for k in self.qvalue_network.in_keys if k != keys.joint_action)], "MADDPGLoss")
        with torch.no_grad():
            # [*B, n, A]
            next_actions = _greedy_one_hot(self._logits(next_td, self.target_actor_network_params))
            next_q = self._q(next_td, self._same_for_every_row(next_actions),
                             self.target_qvalue_network_params)
            target = td0_target(self, reward, done, terminated, next_q)  # y_i, [*B, n, 1]
        taken = F.one_hot(tensordict.get(keys.action).long(), next_actions.shape[-1]).to(reward.dtype)
        q = self._q(tensordict, self._same_for_every_row(taken), self.qvalue_network_params)  # [*B, n, 1]
        td_error = q - target
        loss = self._reduce_loss(td_error.pow(2).sum((-2, -1)), tensordict=tensordict)
        return loss, {"td_error": td_error.detach(), "q": q.detach(), "target": target}

    def actor_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        logits = self._logits(tensordict, self.actor_network_params)  # [*B, n, A]
        *batch, n, A = logits.shape
        sampled = straight_through_gumbel(logits, self.temperature)  # a_i, one-hot forward, [*B, n, A]
        greedy = _greedy_one_hot(logits.detach())  # the others' current greedy actions, [*B, n, A]
        own = torch.eye(n, dtype=logits.dtype, device=logits.device).unsqueeze(-1)  # [n(i), n(j), 1]
        # row i: agent i's sample in slot i, the others' greedy actions elsewhere: [*B, n(i), n(j), A]
        joint = own * sampled.unsqueeze(-3) + (1 - own) * greedy.unsqueeze(-3)
        q = self._q(tensordict, joint.reshape(*batch, n, n * A), self.qvalue_network_params.detach())
        per_sample = (-q.squeeze(-1) + self.logits_reg_coeff * logits.pow(2).mean(-1)).mean(-1)  # [*B]
        with torch.no_grad():  # H(softmax(logits_i)), the policy the Gumbel samples are drawn from: [*B, n]
            log_pi = logits.log_softmax(-1)
            entropy = -(log_pi.exp() * log_pi).sum(-1)
        return self._reduce_loss(per_sample, tensordict=tensordict), {"entropy": entropy}

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        loss_qvalue, meta = self.qvalue_loss(tensordict)
        loss_actor, actor_meta = self.actor_loss(tensordict)
        return TensorDict({"loss_actor": loss_actor, "loss_qvalue": loss_qvalue,
                           "td_error": meta["td_error"].abs().mean(), "q_mean": meta["q"].mean(),
                           "target_mean": meta["target"].mean(), "entropy": actor_meta["entropy"].mean()},
                          batch_size=[])
