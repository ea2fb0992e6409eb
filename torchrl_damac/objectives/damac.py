"""DAMAC: Domain-Aware Multiagent Actor-Critic as a TorchRL loss (paper section IV, eq. 1-3).

Notation (shapes of one flat replay-buffer batch ``[*B]``; ``n`` agents, ``A`` actions):

* ``o``, ``o'``: all agents' observations at t and t+1, ``("agents", "observation")`` ``[*B, n, o_dim]``.
* ``u``: the agents' actions, ``("agents", "action")`` int64 ``[*B, n]``.
* ``r_i``: ``("next", "agents", "reward")`` ``[*B, n, 1]``.
* ``lambda_i``: the domain utility in (0, 1], ``("agents", "lambda")`` ``[*B, n, 1]``, written by
  :class:`~torchrl_damac.domain.AStarLambda` at o_t (root) and at o_{t+1} (under ``"next"``).
* ``Q_i(o, (., u_-i))``: the counterfactual critic's row i, ``("agents", "action_value")`` ``[*B, n, A]``.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from tensordict.nn import ProbabilisticTensorDictSequential, TensorDictModule, dispatch
from tensordict.utils import NestedKey, unravel_key
from torchrl.objectives import LossModule
from torchrl.objectives.utils import ValueEstimators

from .utils import (
    make_td0_estimator, next_entries, next_reward, params_in_module, reward_and_flags, td0_target,
)

__all__ = ["DAMACLoss", "sample_categorical"]

_LAMBDA_READINGS = ("next", "current")
_PRIORITY_REDUCTIONS = ("mean", "max")
_REDUCTIONS = ("mean", "sum", "none")


def _check_coeff(name: str, value) -> None:
    """Reject a negative or non-finite coefficient (beta, entropy_coeff) with its value."""
    if value is None or isinstance(value, bool):
        raise ValueError(f"{name} must be a float >= 0, got {value!r}")
    as_tensor = torch.as_tensor(value)
    if as_tensor.numel() != 1 or not torch.isfinite(as_tensor).all() or (as_tensor < 0).any():
        raise ValueError(f"{name} must be a finite float >= 0, got {value!r}")


def sample_categorical(probs: torch.Tensor) -> torch.Tensor:
    """One draw per row of ``Categorical(probs)`` by inverting the CDF: ``[*S, A] -> int64 [*S]``.

    ``P(k) = P(cdf[k-1] <= U < cdf[k]) = probs[k]`` for ``U ~ U[0, 1)``; a few elementwise ops instead
    of ``torch.multinomial``, whose CPU kernel draws row by row, where these ops vectorise over all
    ``[1024, n, 5]`` rows at once.
    """
    cdf = probs.cumsum(-1)  # [*S, A]
    uniform = torch.rand(probs.shape[:-1] + (1,), dtype=probs.dtype, device=probs.device)  # [*S, 1]
    return (cdf <= uniform).sum(-1).clamp_max_(probs.shape[-1] - 1)  # clamp: cdf[-1] may round below 1


def _attention_logit_scale(critic: torch.nn.Module) -> float | None:
    """``s`` with ``attention_logits = s * q . k`` for the attention critic inside ``critic`` (its
    ``attention_logit_scale``, ``1/sqrt(d)`` in :class:`~torchrl_damac.modules.AttentionCritic`), or ``None``
    where ``critic`` holds no module with that attribute."""
    for module in critic.modules():
        scale = getattr(module, "attention_logit_scale", None)
        if scale is not None:
            return float(scale)
    return None


def _log_probs(dist) -> tuple[torch.Tensor, torch.Tensor]:
    """``(log pi, pi)`` ``[*S, A]`` of a categorical distribution.

    ``Categorical`` keeps normalised logits (``log pi``), so ``pi = exp(log pi)``: one elementwise op,
    where ``dist.probs`` runs a softmax along rows of ``A = 5``, too short for torch's CPU softmax to
    vectorise.
    """
    if not isinstance(dist, torch.distributions.Categorical):
        raise TypeError(
            "DAMACLoss needs a categorical policy (torch.distributions.Categorical or a subclass such as "
            f"torchrl's MaskedCategorical), got {type(dist).__name__}"
        )
    # -inf (masked actions) -> the most negative float, so that 0 * log 0 = 0 in the entropy
    log_pi = dist.logits.clamp_min(torch.finfo(dist.logits.dtype).min)
    return log_pi, log_pi.exp()


class DAMACLoss(LossModule):
    r"""The DAMAC loss: a counterfactual multi-agent actor-critic whose critic target carries the
    domain utility ``beta * lambda`` (eq. 1-3 of I. Saeed, A. C. Cullen, S. Erfani and T. Alpcan,
    "Domain-Aware Multiagent Reinforcement Learning in Navigation", IJCNN 2021,
    doi:10.1109/IJCNN52387.2021.9533975).

    **Critic (eq. 2).** For every agent i, with the target critic ``Q^{psi_bar}`` and the target
    policy ``pi^{theta_bar}``:

    .. math::
        y_i = r_i + \beta \lambda_i + \gamma (1 - \text{terminated})
              \sum_{u'_i} \pi^{\bar\theta}_i(u'_i | o'_i) Q^{\bar\psi}_i(o', (u'_i, u'_{-i})),
        \qquad u'_{-i} \sim \pi^{\bar\theta}_{-i}(o'),

    i.e. the expectation over ``u' ~ pi_target(o')`` is exact over agent i's own action and sampled
    for the others. Only ``terminated`` stops the bootstrap: a time limit (``truncated``) bootstraps.
    ``loss_qvalue = mean_batch sum_i (Q_i(o, u)[u_i] - y_i)^2`` with ``u`` the buffer's actions.
    Which lambda enters is ``lambda_reading``: ``"next"`` (default) reads ``("next", "agents",
    "lambda")``, the utility of o_{t+1}, i.e. of where the action led (eq. 1 writes
    ``lambda(x_t, u_t)``, and MPE computes rewards after the physics step); ``"current"`` reads the
    root ``("agents", "lambda")``, the utility of o_t (Algorithm 1's literal reading).

    **Actor (eq. 3).** Actions for *all* agents are sampled from the current policies,
    ``u ~ pi^theta(o)`` (not the buffer's), then with the critic held fixed

    .. math::
        A_i = Q_i(o, (u_i, u_{-i})) - b_i, \qquad b_i = \sum_{u'} \pi_i(u' | o_i) Q_i(o, (u', u_{-i})),

        \text{loss\_actor} = -\operatorname{mean}_{batch, i}\big[\log \pi_i(u_i | o_i)\,
            \operatorname{sg}(A_i + \beta \lambda_i)\big] - c_H \operatorname{mean}[H(\pi_i(\cdot | o_i))].

    With a *state* utility (lambda does not depend on u_i, as for :class:`AStarLambda`), the
    ``beta * lambda_i`` term does not change the expectation of this gradient (``E[grad log pi] = 0``);
    it only adds variance. The domain knowledge reaches the policy through the critic (eq. 2);
    ``lambda_in_actor=False`` drops the term from the actor's weight.

    The draws ``u'`` and ``u`` are made explicitly from the policies' distributions (``get_dist``):
    a loss's ``forward`` runs under ``ExplorationType.DETERMINISTIC``, where ``actor(td)`` would
    return the argmax. One call costs two policy passes (target on o', current on o) and three
    critic passes (target on (o', u'), current on (o, u_buffer) with gradient, current on (o, u)
    without); ``loss_actor`` reaches only the actor's parameters and ``loss_qvalue`` only the critic's.

    ``entropy_coeff`` (``c_H``, 0 for DAMAC) adds an entropy bonus to the actor loss and, with
    ``entropy_in_target=True``, the soft-value term ``c_H H(pi_target(o'_i))`` to the bootstrapped
    value (as MAAC/SAC do); with ``entropy_coeff = 0`` both are exactly eq. 2-3.

    Args:
        actor_network: the decentralised probabilistic actor (e.g. :func:`~torchrl_damac.modules.make_actor`),
            reading ``("agents", "observation")`` and writing ``("agents", "logits")`` and a categorical
            ``("agents", "action")``.
        qvalue_network: the counterfactual critic (e.g. :func:`~torchrl_damac.modules.make_critic`),
            reading ``("agents", "observation")`` ``[*B, n, o]`` and ``("agents", "action")`` ``[*B, n]``,
            writing ``("agents", "action_value")`` ``[*B, n, A]`` with entry
            ``[b, i, u] = Q_i(o, (u, u_-i))``.

    Keyword Args:
        beta: weight of the domain utility, ``>= 0`` (1 in the paper; 0 recovers plain MARL and then
            the lambda entries may be absent). A schedulable buffer: ``loss.beta = 0.5`` works.
        lambda_reading: ``"next"`` (lambda of o_{t+1}, default) or ``"current"`` (lambda of o_t).
        lambda_in_actor: add ``beta * lambda_i`` to the advantage in the actor loss, as eq. 3 writes it
            (``True``, default). ``False`` keeps lambda in the critic target only: the expected policy
            gradient is the same (see above), without the variance. With lambda in [0.5, 1] and
            advantages of order 0.01 (measured on Bottleneck by ``benchmarks/ad_hoc/policy_diagnosis.py``)
            the eq. 3 weight is ~99% lambda.
        entropy_coeff: entropy bonus ``c_H >= 0`` (0 for DAMAC). A schedulable buffer.
        entropy_in_target: add ``c_H * H(pi_target(o'_i))`` to the bootstrapped value (soft target).
        logits_reg_coeff: MAAC's policy regulariser: ``+ logits_reg_coeff * mean(logits^2)`` (the
            actor's raw logits, mean over batch, agents and actions) in ``loss_actor``; 0 (default)
            for DAMAC, 1e-3 in MAAC.
        attention_reg_coeff: MAAC's attention regulariser for an attention critic
            (:func:`~torchrl_damac.modules.make_attention_critic`): ``+ attention_reg_coeff *
            sum_{i, heads} mean_{batch, j != i}((q_i . k_j)^2)`` in ``loss_qvalue``, on the *raw* products
            ``q_i . k_j`` (before the softmax's ``1/sqrt(d)``, as MAAC squares them), from the current
            critic's pass on the buffer's actions; 0 (default), 1e-3 in MAAC. MAAC adds, for each agent
            i, ``1e-3 * sum_heads mean_{batch, j != i}(...)`` to its critic loss, a sum over agents of
            batch-mean squared errors: with ``reduction="mean"`` and no importance weights this loss adds
            exactly that (per sample ``sum_{i, heads} mean_{j != i}``, then the batch mean); importance
            weights and ``"sum"`` / ``"none"`` weight or keep it per sample as they do the TD term.
        delay_actor: keep a target policy (``True``, default) moved by a ``SoftUpdate``.
        delay_qvalue: keep a target critic (``True``, default) moved by a ``SoftUpdate``.
        priority_reduction: how the per-agent ``|TD error|`` ``[*B, n, 1]`` is reduced to the per-sample
            priority ``[*B]`` written under ``tensor_keys.priority``: ``"mean"`` or ``"max"``.
        reduction: ``"mean"`` (default), ``"sum"`` or ``"none"`` over the batch dimensions. With
            importance weights ``w`` under ``tensor_keys.priority_weight`` (a prioritized buffer), both
            losses are TorchRL's weighted mean ``sum_b w_b l_b / sum_b w_b``.

    Outputs (``forward``), a ``TensorDict`` with ``batch_size=[]``:
        ``loss_actor``, ``loss_qvalue``, and the detached diagnostics ``td_error`` (mean ``|Q - y|``),
        ``advantage`` (mean ``A_i``), ``lambda_term`` (mean ``beta * lambda_i``), ``entropy`` (mean policy
        entropy), ``q_mean`` (mean ``Q_i(o, u)`` at the buffer actions), ``target_mean`` (mean ``y_i``).
        The input tensordict receives the per-sample priority ``[*B]`` under ``tensor_keys.priority``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.objectives import SoftUpdate
        >>> from torchrl_damac.modules import make_actor, make_critic
        >>> B, n, o = 8, 3, 18
        >>> loss = DAMACLoss(make_actor(n, o), make_critic(n, o), beta=1.0)
        >>> _ = loss.make_value_estimator(gamma=0.99)
        >>> updater = SoftUpdate(loss, tau=1e-3)
        >>> agents = lambda: {"observation": torch.randn(B, n, o), "lambda": torch.rand(B, n, 1)}
        >>> batch = TensorDict({
        ...     "agents": TensorDict({**agents(), "action": torch.randint(5, (B, n))}, [B, n]),
        ...     "next": TensorDict({
        ...         "agents": TensorDict({**agents(), "reward": torch.randn(B, n, 1)}, [B, n]),
        ...         "done": torch.zeros(B, 1, dtype=torch.bool),
        ...         "terminated": torch.zeros(B, 1, dtype=torch.bool)}, [B]),
        ... }, [B])
        >>> out = loss(batch)
        >>> sorted(out.keys())  # doctest: +NORMALIZE_WHITESPACE
        ['advantage', 'entropy', 'lambda_term', 'loss_actor', 'loss_qvalue',
         'q_mean', 'target_mean', 'td_error']
        >>> (out["loss_actor"] + out["loss_qvalue"]).backward()
        >>> updater.step()
        >>> batch["td_error"].shape
        torch.Size([8])
    """

    @dataclass
    class _AcceptedKeys:
        """Where the loss reads its inputs (``set_keys(name=key)`` remaps them).

        Attributes:
            action: the agents' actions, int64 ``[*B, n]``. Defaults to ``("agents", "action")``.
            action_value: the critic's output ``[*B, n, A]``. Defaults to ``("agents", "action_value")``.
            domain_utility: lambda ``[*B, n, 1]`` (read at the root and under ``"next"``).
                Defaults to ``("agents", "lambda")``.
            reward: per-agent reward under ``"next"``, ``[*B, n, 1]``. Defaults to ``("agents", "reward")``.
            done: under ``"next"``, ``[*B, 1]`` (expanded to the agents inside) or ``[*B, n, 1]``.
                Defaults to ``"done"``.
            terminated: under ``"next"``, same shapes as ``done``; the only flag that stops the
                bootstrap. Defaults to ``"terminated"``.
            priority: where the per-sample priority ``[*B]`` is written. Defaults to ``"td_error"``.
            priority_weight: importance weights ``[*B]`` of a prioritized buffer, if present.
                Defaults to ``"priority_weight"``.
            logits: the actor's raw (unnormalised) logits ``[*B, n, A]``, read for
                ``logits_reg_coeff``. Defaults to ``("agents", "logits")``.
            attention_logits: an attention critic's logits ``[*B, n, heads, n]``
                (``attention_logit_scale * q_i . k_j``, 0 for ``j = i``), read for ``attention_reg_coeff``.
                Defaults to ``("agents", "attention_logits")``.
        """

        action: NestedKey = ("agents", "action")
        action_value: NestedKey = ("agents", "action_value")
        domain_utility: NestedKey = ("agents", "lambda")
        reward: NestedKey = ("agents", "reward")
        done: NestedKey = "done"
        terminated: NestedKey = "terminated"
        priority: NestedKey = "td_error"
        priority_weight: NestedKey = "priority_weight"
        logits: NestedKey = ("agents", "logits")
        attention_logits: NestedKey = ("agents", "attention_logits")

    default_keys = _AcceptedKeys
    tensor_keys: _AcceptedKeys
    default_value_estimator = ValueEstimators.TD0
    SUPPORTED_VALUE_ESTIMATORS = (ValueEstimators.TD0,)
    out_keys = [
        "loss_actor", "loss_qvalue", "td_error", "advantage", "lambda_term", "entropy", "q_mean",
        "target_mean",
    ]
    _schedulable_buffers = frozenset({"beta", "entropy_coeff"})

    actor_network: ProbabilisticTensorDictSequential
    actor_network_params: TensorDictParams
    target_actor_network_params: TensorDictParams
    qvalue_network: TensorDictModule
    qvalue_network_params: TensorDictParams
    target_qvalue_network_params: TensorDictParams

    def __init__(
        self,
        actor_network: ProbabilisticTensorDictSequential,
        qvalue_network: TensorDictModule,
        *,
        beta: float = 1.0,
        lambda_reading: str = "next",
        lambda_in_actor: bool = True,
        entropy_coeff: float = 0.0,
        entropy_in_target: bool = True,
        logits_reg_coeff: float = 0.0,
        attention_reg_coeff: float = 0.0,
        delay_actor: bool = True,
        delay_qvalue: bool = True,
        priority_reduction: str = "mean",
        reduction: str = "mean",
    ):
        _check_coeff("beta", beta)
        _check_coeff("entropy_coeff", entropy_coeff)
        _check_coeff("logits_reg_coeff", logits_reg_coeff)
        _check_coeff("attention_reg_coeff", attention_reg_coeff)
        if lambda_reading not in _LAMBDA_READINGS:
            raise ValueError(
                f"lambda_reading must be one of {list(_LAMBDA_READINGS)}, got {lambda_reading!r}"
            )
        if priority_reduction not in _PRIORITY_REDUCTIONS:
            raise ValueError(
                f"priority_reduction must be one of {list(_PRIORITY_REDUCTIONS)}, got {priority_reduction!r}"
            )
        if reduction not in _REDUCTIONS:
            raise ValueError(f"reduction must be one of {list(_REDUCTIONS)}, got {reduction!r}")
        if not hasattr(actor_network, "get_dist"):
            raise TypeError(
                "actor_network must be a probabilistic actor with get_dist() "
                "(e.g. torchrl's ProbabilisticActor), "
                f"got {type(actor_network).__name__}"
            )
        super().__init__()
        self._in_keys = None
        self._leaves_cache = {}  # params_in_module's parameter lists, emptied by _apply (device moves)
        self.lambda_reading = lambda_reading
        if not isinstance(lambda_in_actor, bool):
            raise TypeError(f"lambda_in_actor must be a bool, got {lambda_in_actor!r}")
        self.lambda_in_actor = lambda_in_actor
        self.entropy_in_target = bool(entropy_in_target)
        self.logits_reg_coeff = float(logits_reg_coeff)
        self.attention_reg_coeff = float(attention_reg_coeff)
        self.priority_reduction = priority_reduction
        self.reduction = reduction
        self.delay_actor = bool(delay_actor)
        self.delay_qvalue = bool(delay_qvalue)
        # theta, theta_bar (target policy) and psi, psi_bar (target critic) of Algorithm 1
        self.convert_to_functional(actor_network, "actor_network", create_target_params=self.delay_actor)
        self.convert_to_functional(qvalue_network, "qvalue_network", create_target_params=self.delay_qvalue)
        # attention_logits = scale * q.k: attention_reg_coeff squares q.k, as MAAC (None: no attention critic)
        self._attention_logit_scale = _attention_logit_scale(qvalue_network)
        self.register_coeff_buffer("beta", beta.float() if torch.is_tensor(beta) else float(beta))
        self.register_coeff_buffer(
            "entropy_coeff",
            entropy_coeff.float() if torch.is_tensor(entropy_coeff) else float(entropy_coeff),
        )

    def _apply(self, *args, **kwargs):
        self._leaves_cache = {}
        return super()._apply(*args, **kwargs)

    def __setattr__(self, name: str, value) -> None:
        if name in self._schedulable_buffers and "_buffers" in self.__dict__ and name in self._buffers:
            _check_coeff(name, value)
        super().__setattr__(name, value)

    # ------------------------------------------------------------------ keys
    def _set_in_keys(self) -> None:
        keys = self.tensor_keys
        network_keys = (*self.actor_network.in_keys, *self.qvalue_network.in_keys)
        obs_keys = [k for k in network_keys if k != keys.action]
        in_keys = [*obs_keys, keys.action]
        in_keys += [unravel_key(("next", k)) for k in obs_keys]
        in_keys += [unravel_key(("next", k)) for k in (keys.reward, keys.done, keys.terminated)]
        utility = keys.domain_utility if self.lambda_reading == "current" else ("next", keys.domain_utility)
        in_keys.append(unravel_key(utility))
        self._in_keys = list(dict.fromkeys(in_keys))

    @property
    def in_keys(self):
        if self._in_keys is None:
            self._set_in_keys()
        return self._in_keys

    @in_keys.setter
    def in_keys(self, values):
        self._in_keys = values

    def make_value_estimator(self, value_type: ValueEstimators | None = None, **hyperparams):
        """Set the return estimator; TD(0) is the one eq. 2 uses (``make_value_estimator(gamma=0.99)``)."""
        return make_td0_estimator(self, value_type, hyperparams, self.SUPPORTED_VALUE_ESTIMATORS)

    # ---------------------------------------------------------------- inputs
    def _domain_utility(self, tensordict: TensorDictBase, reward_shape: torch.Size) -> torch.Tensor:
        """``beta * lambda_i`` ``[*B, n, 1]`` (zeros if beta = 0 and lambda is absent)."""
        key = self.tensor_keys.domain_utility
        key = unravel_key(("next", key)) if self.lambda_reading == "next" else key
        lambda_ = tensordict.get(key, None)
        if lambda_ is None:
            if float(self.beta) == 0.0:
                return torch.zeros(reward_shape, dtype=self.beta.dtype, device=self.beta.device)
            raise KeyError(
                f"DAMACLoss(beta={float(self.beta)}, lambda_reading={self.lambda_reading!r}) needs the "
                "domain utility "
                f"under {key}; add AStarLambda to the env (make_env(..., domain_knowledge=True)), point "
                "set_keys(domain_utility=...) at it, or use beta=0"
            )
        if lambda_.shape != reward_shape:
            raise ValueError(
                f"the domain utility {key} must have the reward's shape {list(reward_shape)} "
                "([*B, n_agents, 1]), "
                f"got {list(lambda_.shape)}"
            )
        return self.beta * lambda_

    # ---------------------------------------------------------------- critic
    @torch.no_grad()
    def _next_state_value(self, tensordict: TensorDictBase) -> torch.Tensor:
        """``E_{u' ~ pi_target(o')}[Q_target_i(o', u')]`` ``[*B, n, 1]`` (eq. 2), exact over u'_i.

        One target-policy pass on o' samples u' for all agents; one target-critic pass gives
        ``Q_target_i(o', (., u'_-i))`` ``[*B, n, A]``, which does not depend on u'_i, so the own-action
        expectation is a dot product with ``pi_target_i(. | o'_i)``.
        """
        keys = self.tensor_keys
        reads = [*self.actor_network.in_keys, *(k for k in self.qvalue_network.in_keys if k != keys.action)]
        next_td = next_entries(tensordict, reads, "DAMACLoss").copy()
        with params_in_module(self.target_actor_network_params, self.actor_network, self._leaves_cache):
            next_dist = self.actor_network.get_dist(next_td)
        next_log_pi, next_pi = _log_probs(next_dist)  # log pi_target(. | o'_i), pi_target: [*B, n, A]
        next_td.set(keys.action, sample_categorical(next_pi))  # u' ~ pi_target(o'), [*B, n]
        with params_in_module(self.target_qvalue_network_params, self.qvalue_network, self._leaves_cache):
            # Q_target_i(o', (., u'_-i)), [*B, n, A]
            next_q = self.qvalue_network(next_td).get(keys.action_value)
        next_value = (next_pi * next_q).sum(-1, keepdim=True)  # sum_u' pi_target(u'|o'_i) Q, [*B, n, 1]
        if self.entropy_in_target and float(self.entropy_coeff) != 0.0:
            # H(pi_target(. | o'_i)), [*B, n, 1]
            next_entropy = -(next_pi * next_log_pi).sum(-1, keepdim=True)
            next_value = next_value + self.entropy_coeff * next_entropy  # soft value (MAAC)
        return next_value

    def qvalue_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        """Eq. 2: ``sum_i (Q_i(o, u)[u_i] - y_i)^2`` per sample, reduced over the batch.

        Returns:
            ``(loss_qvalue, metadata)``; metadata holds ``td_error`` ``[*B, n, 1]`` (``Q - y``, detached),
            ``q`` (``Q_i(o, u)`` at the buffer actions, ``[*B, n, 1]``), ``target`` (``y_i``, ``[*B, n, 1]``)
            and ``lambda_term`` (``beta * lambda_i``, ``[*B, n, 1]``).
        """
        keys = self.tensor_keys
        reward, done, terminated = reward_and_flags(tensordict, keys, "DAMACLoss")  # r_i, flags: [*B, n, 1]
        lambda_term = self._domain_utility(tensordict, reward.shape)  # beta * lambda_i, [*B, n, 1]
        next_value = self._next_state_value(tensordict)  # E[Q_target_i(o', u')], [*B, n, 1]
        # y_i = (r_i + beta lambda_i) + gamma (1 - terminated) E[...] through TorchRL's TD(0) estimator
        target = td0_target(self, reward + lambda_term, done, terminated, next_value)  # y_i, [*B, n, 1]

        critic_td = tensordict.select(*self.qvalue_network.in_keys, strict=False)
        with params_in_module(self.qvalue_network_params, self.qvalue_network, self._leaves_cache):
            critic_out = self.qvalue_network(critic_td)
        q_all = critic_out.get(keys.action_value)  # Q_i(o, (., u_-i)), [*B, n, A]
        action = tensordict.get(keys.action)  # buffer actions u, [*B, n]
        q_taken = q_all.gather(-1, action.unsqueeze(-1))  # Q_i(o, u), [*B, n, 1]
        td_error = q_taken - target  # [*B, n, 1]
        per_sample = td_error.pow(2).sum(dim=(-2, -1))  # sum over agents i (eq. 2), [*B]
        if self.attention_reg_coeff:
            logits = critic_out.get(keys.attention_logits, None)  # [*B, n, heads, n], 0 for j = i
            if logits is None:
                raise KeyError(f"DAMACLoss(attention_reg_coeff={self.attention_reg_coeff}) needs the critic "
                               f"to write {keys.attention_logits} "
                               "(an attention critic: make_attention_critic)")
            scale = self._attention_logit_scale
            if scale is None:
                raise KeyError(f"DAMACLoss(attention_reg_coeff={self.attention_reg_coeff}) needs the "
                               "critic's attention_logit_scale (logits = scale * q.k; an attention critic: "
                               "make_attention_critic)")
            # MAAC: sum over agents i and heads of mean over (batch, j != i) of the raw (q_i . k_j)^2 =
            # (logit / scale)^2; the diagonal is 0, so the sum over j is over j != i: [*B]
            raw_square = logits.pow(2).sum((-3, -2, -1)) * (1.0 / (scale * scale * (logits.shape[-1] - 1)))
            per_sample = per_sample + self.attention_reg_coeff * raw_square
        weights = self._maybe_get_priority_weight(tensordict)
        loss = self._reduce_loss(per_sample, tensordict=tensordict, weights=weights)
        metadata = {"td_error": td_error.detach(), "q": q_taken.detach(), "target": target,
                    "lambda_term": lambda_term}
        return loss, metadata

    # ----------------------------------------------------------------- actor
    def actor_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        """Eq. 3: ``-mean_i log pi_i(u_i|o_i) sg(A_i + beta lambda_i) - c_H mean_i H(pi_i)`` per sample.

        Returns:
            ``(loss_actor, metadata)``; metadata holds ``advantage`` ``A_i`` ``[*B, n]`` and ``entropy``
            ``H(pi_i(. | o_i))`` ``[*B, n]``, both detached.
        """
        keys = self.tensor_keys
        actor_td = tensordict.select(*self.actor_network.in_keys, strict=False)
        with params_in_module(self.actor_network_params, self.actor_network, self._leaves_cache):
            dist = self.actor_network.get_dist(actor_td)  # pi_theta_i(. | o_i), logits [*B, n, A]
        log_pi, pi = _log_probs(dist)  # log pi_i(. | o_i), pi_i(. | o_i): [*B, n, A]
        action = sample_categorical(pi.detach())  # u ~ pi_theta(o), all agents, not the buffer's: [*B, n]
        log_prob = log_pi.gather(-1, action.unsqueeze(-1)).squeeze(-1)  # log pi_i(u_i | o_i), [*B, n]
        entropy = -(pi * log_pi).sum(-1)  # H(pi_i(. | o_i)), [*B, n]
        with torch.no_grad():  # the critic is held fixed: loss_actor reaches only the actor's parameters
            critic_td = tensordict.select(*self.qvalue_network.in_keys, strict=False)
            critic_td.set(keys.action, action)
            with params_in_module(self.qvalue_network_params, self.qvalue_network, self._leaves_cache):
                q = self.qvalue_network(critic_td).get(keys.action_value)  # Q_i(o, (., u_-i)), [*B, n, A]
            baseline = (pi * q).sum(-1)  # b_i = sum_u' pi_i(u'|o_i) Q_i(o, (u', u_-i)), [*B, n]
            advantage = q.gather(-1, action.unsqueeze(-1)).squeeze(-1) - baseline  # A_i, [*B, n]
            weight = advantage  # detached; + beta lambda_i (eq. 3) unless lambda is in the critic only
            if self.lambda_in_actor:
                reward_shape = next_reward(tensordict, keys, "DAMACLoss").shape
                weight = weight + self._domain_utility(tensordict, reward_shape).squeeze(-1)  # [*B, n]
        # mean over agents (eq. 3 and the entropy bonus), [*B]
        per_sample = -(log_prob * weight).mean(-1) - self.entropy_coeff * entropy.mean(-1)
        if self.logits_reg_coeff:  # MAAC: 1e-3 * mean(raw logits^2), here also averaged over agents
            raw_logits = actor_td.get(keys.logits)  # written by the actor's pass above, [*B, n, A]
            per_sample = per_sample + self.logits_reg_coeff * raw_logits.pow(2).mean((-2, -1))
        weights = self._maybe_get_priority_weight(tensordict)
        loss = self._reduce_loss(per_sample, tensordict=tensordict, weights=weights)
        return loss, {"advantage": advantage, "entropy": entropy.detach()}

    # --------------------------------------------------------------- forward
    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Both losses and the diagnostics on a flat batch of transitions ``[*B]``; writes the priority."""
        loss_qvalue, critic_meta = self.qvalue_loss(tensordict)
        loss_actor, actor_meta = self.actor_loss(tensordict)
        abs_td = critic_meta["td_error"].abs()  # [*B, n, 1]
        if self.priority_reduction == "max":
            priority = abs_td.amax(dim=(-2, -1))
        else:
            priority = abs_td.mean(dim=(-2, -1))
        tensordict.set(self.tensor_keys.priority, priority)  # [*B]
        return TensorDict(
            {
                "loss_actor": loss_actor,
                "loss_qvalue": loss_qvalue,
                "td_error": abs_td.mean(),
                "advantage": actor_meta["advantage"].mean(),
                "lambda_term": critic_meta["lambda_term"].mean(),
                "entropy": actor_meta["entropy"].mean(),
                "q_mean": critic_meta["q"].mean(),
                "target_mean": critic_meta["target"].mean(),
            },
            batch_size=[],
        )
