"""The algorithm interface: what a method declares and how the training loops drive it.

An :class:`Algorithm` owns a TorchRL loss, its optimisers and its target updates. It declares
whether it learns on-policy (each collected batch of whole episodes is used once, then dropped) or
off-policy (transitions go to a replay buffer the loop samples from), and it implements one
``update``: a gradient step on a replay sample, or the whole learning phase on one fresh batch. The
loops in :mod:`torchrl_damac.train` call only this interface and never name a method, as
BenchMARL's ``Algorithm`` classes are used by its ``Experiment``.

"+ lambda" (the paper's domain knowledge) is one knob, ``beta``, for every algorithm:
algorithms with ``lambda_through_loss = True`` (DAMAC, MAAC) hand it to their loss (eq. 2-3);
the others get their training rewards shaped by :class:`~torchrl_damac.domain.LambdaRewardShaping`,
``r_i + beta * lambda_i(o_{t+1})`` (paper eq. 4). The environment, and so the logged and evaluated
returns, are the same for every algorithm: shaping touches only the batches a loss learns from.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Optional

import torch
from tensordict import TensorDictBase
from tensordict.utils import unravel_key
from torchrl.envs import Transform
from torchrl.objectives import LossModule

from ..domain import LambdaRewardShaping
from ..modules import NetworkSpec
from ..replica_layout import ReplicaLayout, clip_grad_norm_per_replica_
from .reward_normalisation import ReplayRewardNormalisation

__all__ = ["AlgoConfig", "Algorithm", "OffPolicyActorCritic", "clip_grad_norm_per_replica_",
           "update_diagnostics"]


@dataclass
class AlgoConfig:
    """Settings every algorithm has (the paper's shared settings, section V-A, as defaults)."""

    name: str = "damac"
    beta: float = 1.0  # weight of the utility lambda; 0 = the method without domain knowledge
    gamma: float = 0.99
    lr_actor: float = 1e-3
    lr_critic: float = 1e-3
    hidden: int = 128  # width of the 2 hidden layers
    depth: int = 2
    share_params: bool = False  # one actor / critic for all agents instead of one each
    # clip the actor's (and, unless critic_max_grad_norm, the critic's) gradient
    max_grad_norm: Optional[float] = None
    critic_max_grad_norm: Optional[float] = None  # clip the critic's gradient; None: max_grad_norm
    # how lambda shapes the reward of the methods that take it there (MADDPG, COMA, MAPPO):
    # next: r + beta lambda(o') (the paper's "X + lambda") | current: r + beta lambda(o) |
    # potential: r + beta (gamma lambda(o') - lambda(o)), potential-based (Ng et al. 1999), which leaves the
    # optimal policies unchanged
    lambda_shaping: str = "next"

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first bad value (subclasses extend it)."""
        def positive(key):  # inf passes "> 0" and nan fails every comparison: both are refused here
            value = getattr(self, key)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"config algo.{key}={value!r} is not allowed: must be a finite number > 0")

        if not (isinstance(self.beta, (int, float)) and math.isfinite(self.beta) and self.beta >= 0):
            raise ValueError(f"config algo.beta={self.beta!r} is not allowed: beta must be >= 0 "
                             "(0 recovers plain MARL)")
        if self.lambda_shaping not in LambdaRewardShaping.READINGS:
            raise ValueError(f"config algo.lambda_shaping={self.lambda_shaping!r} is not allowed: "
                             f"{' | '.join(LambdaRewardShaping.READINGS)}")
        if not 0 <= self.gamma <= 1:
            raise ValueError(f"config algo.gamma={self.gamma!r} is not allowed: must be in [0, 1]")
        for key in ("lr_actor", "lr_critic", "hidden", "depth"):
            positive(key)
        if not (math.isfinite(getattr(self, "entropy_coeff", 0.0))
                and getattr(self, "entropy_coeff", 0.0) >= 0):
            raise ValueError(f"config algo.entropy_coeff={self.entropy_coeff!r} is not allowed: "
                             "must be finite, >= 0")
        if hasattr(self, "tau") and not 0 < self.tau <= 1:
            raise ValueError(f"config algo.tau={self.tau!r} is not allowed: must be in (0, 1]")
        for key in ("max_grad_norm", "critic_max_grad_norm"):
            if getattr(self, key) is not None and not getattr(self, key) > 0:
                raise ValueError(f"config algo.{key}={getattr(self, key)!r} is not allowed: "
                                 "must be > 0 or null")


_SHAPING = {"next": "reward shaping r + beta * lambda(o')", "current": "reward shaping r + beta * lambda(o)",
            "potential": "potential-based reward shaping r + beta * (gamma * lambda(o') - lambda(o))"}


class Algorithm:
    """A method behind the training loops.

    Subclasses set the class attributes, build ``self.loss`` (a TorchRL ``LossModule``),
    ``self.actor`` (the decentralised policy the collector runs: sampling under
    ``ExplorationType.RANDOM``, greedy under ``DETERMINISTIC``) and ``self.optimisers``, and
    implement :meth:`update`.

    Args:
        cfg: the algorithm's config (a subclass of :class:`AlgoConfig`).
        n_agents, obs_dim, n_actions: the environment's sizes.
        device: where the networks live.
        replicas: independent copies of the method trained side by side (only where
            ``supports_replicas``). Each batch is then replica-major: of its ``M`` rows, rows
            ``[r*M/R, (r+1)*M/R)`` are replica r's; losses are reduced per replica and summed, so replica
            r's gradient is that of its own mean loss, and the diagnostics are ``[R]`` tensors. Every
            replica-aware step goes through ``self.layout``, a
            :class:`~torchrl_damac.replica_layout.ReplicaLayout`; the networks get the count in
            ``self.networks``, the :class:`~torchrl_damac.modules.NetworkSpec` they are built from.
    """

    config_class: ClassVar[type] = AlgoConfig
    #: True: each collected batch (whole episodes) is learnt from once and dropped; False: replay
    on_policy: ClassVar[bool] = False
    #: True: beta enters the loss (DAMAC, MAAC); False: the training rewards are shaped by beta * lambda
    lambda_through_loss: ClassVar[bool] = False
    #: one line for logs and plots
    title: ClassVar[str] = ""
    #: True: ``replicas > 1`` trains that many independent copies side by side
    supports_replicas: ClassVar[bool] = False
    #: where ``supports_replicas`` is False: why, for the refusal's message
    no_replicas_reason: ClassVar[str] = "it has no replicated networks"

    loss: LossModule
    actor: torch.nn.Module
    optimisers: dict

    @classmethod
    def replicas_refusal(cls, replicas: int) -> str | None:
        """``None`` where ``replicas`` copies side by side are allowed, else why not: the one rule behind
        ``replicas``, for plain-Python construction and for the app's config check. The reason names no
        argument: each caller says what it refused (the constructor ``replicas=R``, the app its config
        key)."""
        if replicas == 1 or cls.supports_replicas:
            return None
        return cls.no_replicas_reason

    def __init__(self, cfg: AlgoConfig, n_agents: int, obs_dim: int, n_actions: int, device="cpu",
                 replicas: int = 1):
        cfg.validate()
        self.layout = ReplicaLayout(replicas)
        refusal = self.replicas_refusal(replicas)
        if refusal:
            from torchrl_damac.algorithms import ALGORITHMS  # the registry imports this module

            supported = [c.__name__ for c in ALGORITHMS.values() if c.supports_replicas]
            raise ValueError(f"replicas={replicas} is not allowed for {type(self).__name__} ({refusal}): "
                             f"replicas are supported by {supported}; build one {type(self).__name__} per "
                             "seed (replicas=1)")
        if replicas != 1 and cfg.share_params:
            raise ValueError(f"share_params=True is not allowed with replicas={replicas}: replicas need "
                             "per-agent networks (one network for all agents has no replica rows); use "
                             "share_params=False or replicas=1")
        self.cfg = cfg
        self.n_agents, self.obs_dim, self.n_actions = n_agents, obs_dim, n_actions
        self.device = torch.device(device)
        self.networks = self._network_spec()
        if self.lambda_through_loss and cfg.lambda_shaping != "next":
            raise ValueError(f"config algo.lambda_shaping={cfg.lambda_shaping!r} is not allowed for "
                             f"{cfg.name}: it takes lambda in its loss, not in the reward "
                             "(algo.lambda_reading chooses lambda(o') or lambda(o) there)")
        self.reward_shaping = (LambdaRewardShaping(beta=float(cfg.beta), reading=cfg.lambda_shaping,
                                                   gamma=float(cfg.gamma))
                               if cfg.beta > 0 and not self.lambda_through_loss else None)
        self.env_steps = 0  # what the loops have collected so far (schedules read it)

    # ------------------------------------------------------------ the interface
    def update(self, data: TensorDictBase) -> dict:
        """Learn from ``data``; return diagnostics as 0-d tensors on the device (or floats), so that an update
        never waits for the device; ``gradient_steps`` (an int) is the number of optimiser steps taken.

        Off-policy: ``data`` is one replay sample ``[batch]``. On-policy: one fresh batch of whole
        episodes ``[num_envs, T]``.
        """
        raise NotImplementedError

    def replay_transform(self, storage) -> Optional[Transform]:
        """A TorchRL replay-buffer transform the off-policy loop appends to its buffer (whose storage is
        ``storage``), run on every sample before :meth:`shape_rewards` and :meth:`update`; ``None``: the
        samples as stored."""
        return None

    def shape_rewards(self, data: TensorDictBase) -> TensorDictBase:
        """``data`` with ``r_i + beta * lambda_i`` when lambda reaches this method through its reward
        (in place on ``data``, which must be a batch the loss owns, not the replay storage)."""
        if self.reward_shaping is not None:
            self.reward_shaping(data)
        return data

    def set_env_steps(self, env_steps: int) -> None:
        """Tell the algorithm how far the run is (env steps across rollouts) before it collects more."""
        self.env_steps = int(env_steps)

    def state_dict(self) -> dict:
        return {"loss": self.loss.state_dict(),
                "optimisers": {k: o.state_dict() for k, o in self.optimisers.items()},
                "extra": self._extra_state()}

    def load_state_dict(self, state: dict) -> None:
        self.loss.load_state_dict(state["loss"])
        for k, o in self.optimisers.items():
            o.load_state_dict(state["optimisers"][k])
        self._load_extra_state(state.get("extra") or {})

    def _extra_state(self) -> dict:
        return {"env_steps": self.env_steps}

    def _load_extra_state(self, extra: dict) -> None:
        self.set_env_steps(extra.get("env_steps", 0))

    def describe(self) -> dict:
        """What the algorithm is: learning regime, loss, networks (class and parameter count), optimisers,
        how lambda reaches it and its update schedule, as plain values (printed by the app)."""
        networks = {}
        for name in ("actor_network", "qvalue_network", "critic_network"):
            params = getattr(self.loss, f"{name}_params", None)
            if params is not None:
                networks[name] = sum(p.numel() for p in params.values(True, True))  # parameters and buffers
        return {"algorithm": self.title or self.cfg.name,
                "learns": "on-policy" if self.on_policy else "off-policy",
                "loss": type(self.loss).__name__, "networks": networks, "optimisers": sorted(self.optimisers),
                "lambda": ("in the loss" if self.lambda_through_loss
                           else _SHAPING[self.cfg.lambda_shaping]),
                "beta": float(self.cfg.beta), "schedule": self.schedule()}

    def schedule(self) -> str:
        """One line: when and how the algorithm updates."""
        return ("replay: train.updates_per_cycle updates every train.steps_per_update env steps"
                if not self.on_policy else "each batch of env.num_envs whole episodes, once")

    # --------------------------------------------------------------- helpers
    def _network_spec(self) -> NetworkSpec:
        """The settings every network of the algorithm is built with (``self.networks``)."""
        c = self.cfg
        return NetworkSpec(num_cells=c.hidden, depth=c.depth, share_params=c.share_params, device=self.device,
                           replicas=self.layout.count)

    def _adam(self, params, lr: float, weight_decay: float = 0.0) -> torch.optim.Adam:
        return torch.optim.Adam(list(params), lr=lr, weight_decay=weight_decay,
                                fused=self.device.type in ("cpu", "cuda"))

    def _step(self, optimiser: str, loss: torch.Tensor, params, max_norm: Optional[float],
              per_agent: bool = False) -> Optional[torch.Tensor]:
        """Backpropagate ``loss``, clip the gradient of ``params`` to ``max_norm`` if set (each replica's on
        its own; with ``per_agent`` each agent's network of each replica on its own, their parameters being
        ``[R*n, ...]`` replica- then agent-major: :meth:`ReplicaLayout.clip_grad_norm_`), step; returns the
        gradient norm before clipping as a tensor on the device (0-d, ``[R]`` or ``[R*n]``; ``None`` when not
        clipped)."""
        opt = self.optimisers[optimiser]
        opt.zero_grad(set_to_none=True)
        loss.backward()
        norm = None
        if max_norm is not None:
            norm = self.layout.clip_grad_norm_(params, max_norm, agents=self.n_agents if per_agent else None)
        opt.step()
        return norm

    @property
    def critic_max_grad_norm(self) -> Optional[float]:
        c = self.cfg
        return c.critic_max_grad_norm if c.critic_max_grad_norm is not None else c.max_grad_norm


class OffPolicyActorCritic(Algorithm):
    """An off-policy actor-critic loss with ``qvalue_loss`` and ``actor_loss`` (DAMAC, MAAC, MADDPG),
    updated in Algorithm 1's order: the critic steps first, the policies then step with the *updated*
    critic on the same sample, then ``SoftUpdate`` moves both targets."""

    on_policy = False
    #: MAAC's reward normalisation of every replay sample (:meth:`replay_transform`)
    normalise_rewards: bool = False
    #: whether the critic has one network per agent, so that ``clip_per_agent`` clips it agent by agent too
    per_agent_critic: bool = False

    @property
    def _clip_actor_per_agent(self) -> bool:
        """``clip_per_agent`` where each agent has a policy of its own (one shared policy: clipped whole)."""
        return bool(getattr(self.cfg, "clip_per_agent", False)) and not self.cfg.share_params

    @property
    def _clip_critic_per_agent(self) -> bool:
        return self._clip_actor_per_agent and self.per_agent_critic

    def __init__(self, cfg, n_agents, obs_dim, n_actions, device="cpu", replicas: int = 1):
        super().__init__(cfg, n_agents, obs_dim, n_actions, device, replicas)
        self.loss = self._build_loss()
        self.loss.make_value_estimator(gamma=cfg.gamma)
        self.optimisers = self.make_optimisers()
        from ..objectives.utils import ForeachSoftUpdate

        # TorchRL's SoftUpdate, one fused lerp
        self.target_updater = ForeachSoftUpdate(self.loss, tau=cfg.tau)

    def make_optimisers(self) -> dict:
        """Adam for the policies and for the critics (the paper: lr 1e-3 each)."""
        c = self.cfg
        return {"actor": self._adam(self.loss.actor_network_params.values(True, True), c.lr_actor),
                "critic": self._adam(self.loss.qvalue_network_params.values(True, True), c.lr_critic,
                                     weight_decay=self._critic_weight_decay())}

    def _build_loss(self) -> LossModule:
        raise NotImplementedError

    def _critic_weight_decay(self) -> float:
        return 0.0

    def reward_normalisation(self, storage) -> ReplayRewardNormalisation:
        """MAAC's reward normalisation over ``storage`` (the replay buffer's), by each replica's column."""
        return ReplayRewardNormalisation(storage, unravel_key(("next", self.loss.tensor_keys.reward)),
                                         self.layout)

    def replay_transform(self, storage) -> Optional[Transform]:
        """:meth:`reward_normalisation` where ``normalise_rewards``: every sampled ``r_i`` becomes
        ``(r_i - mean_i) / std_i`` over the buffer's stored rewards of agent i; the buffer keeps raw
        rewards."""
        return self.reward_normalisation(storage) if self.normalise_rewards else None

    def update(self, sample: TensorDictBase) -> dict:
        """One gradient step of the critic, then of the policies, then the targets, on a replay sample
        ``[R*B]`` (replica-major): each loss is averaged within each replica (``self.layout.mean``; the loss
        is built with ``reduction=self.layout.loss_reduction``) and summed over replicas, so each replica's
        parameters get the gradient of its own mean loss and nothing from the others."""
        layout = self.layout
        loss_qvalue, critic_meta = self.loss.qvalue_loss(sample)
        loss_qvalue = layout.mean(loss_qvalue)  # [] or [R]
        self._step("critic", loss_qvalue.sum(), self.loss.qvalue_network_params.values(True, True),
                   self.critic_max_grad_norm, self._clip_critic_per_agent)
        loss_actor, actor_meta = self.loss.actor_loss(sample)
        loss_actor = layout.mean(loss_actor)
        self._step("actor", loss_actor.sum(), self.loss.actor_network_params.values(True, True),
                   self.cfg.max_grad_norm, self._clip_actor_per_agent)
        self.target_updater.step()
        # tensors on the device: nothing here waits for the device; the Trainer reads them once per
        # logged episode
        out = {"gradient_steps": 1, "loss_actor": loss_actor.detach(), "loss_qvalue": loss_qvalue.detach()}
        return {**out, **update_diagnostics(critic_meta, actor_meta, layout.mean, layout.std)}


def update_diagnostics(critic_meta: dict, actor_meta: dict, mean, std) -> dict:
    """The columns of ``train.csv`` that describe one update, from the losses' metadata.

    ``critic_meta`` may hold ``td_error`` (``Q - y``), ``q`` (``Q_i`` at the buffer actions) and ``target``
    (``y_i``); ``actor_meta`` ``advantage`` (``A_i``) and ``entropy`` (``H(pi_i)``); all per sample and
    agent. ``mean`` and ``std`` reduce a tensor to a 0-d tensor (or, with replicas, to one value per
    replica ``[R]``: :meth:`ReplicaLayout.mean` and :meth:`ReplicaLayout.std`). Returns what is there of:
    ``td_error`` (mean ``|Q - y|``), ``q_mean``,
    ``target_mean``, ``advantage_abs`` (mean ``|A_i|``: the advantage's scale; its mean is about 0 by
    construction, E over ``u ~ pi`` of ``Q - b`` being 0), ``advantage_std`` and ``entropy`` (mean; near 0
    means the policies have collapsed onto one action).
    """
    out = {}
    if "td_error" in critic_meta:
        out["td_error"] = mean(critic_meta["td_error"].abs())
    for name, key in (("q_mean", "q"), ("target_mean", "target")):
        if key in critic_meta:
            out[name] = mean(critic_meta[key].detach())
    if "advantage" in actor_meta:
        advantage = actor_meta["advantage"].detach()
        out["advantage_abs"], out["advantage_std"] = mean(advantage.abs()), std(advantage)
    if "entropy" in actor_meta:
        out["entropy"] = mean(actor_meta["entropy"].detach())
    return out
