"""The decentralised DAMAC actor: one categorical policy pi_i(u_i | o_i) per agent.

Each agent's policy reads only its own observation (decentralised execution, paper section IV) and
is a 2 x 128 leaky-ReLU MLP (paper V-A) that outputs logits over the 5 MPE actions. All agents are
evaluated at once by a :class:`~torchrl.modules.MultiAgentMLP` (its per-agent forward batched by
:class:`~torchrl_damac.modules.batched_mlp.BatchedMultiAgentMLP`), with one parameter set per agent
by default (``share_params=False``) or one shared set.
"""
from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import Categorical as CategoricalSpec
from torchrl.data import Composite
from torchrl.modules import ProbabilisticActor

from .batched_mlp import BatchedMultiAgentMLP
from .spec import NetworkSpec

__all__ = ["EpsilonMixedLogits", "make_actor"]


class EpsilonMixedLogits(nn.Module):
    """Logits ``[*B, n, A]`` -> ``log((1 - eps) softmax(logits) + eps / A)``: pymarl's COMA exploration.

    The output is the log-probability of the mixed policy, so a ``Categorical`` on it samples from
    that policy and its argmax is the unmixed argmax (greedy evaluation is unchanged). ``epsilon`` is a
    buffer (checkpointed with the network); set it with :meth:`set_epsilon` as it anneals.
    """

    def __init__(self, epsilon: float = 0.5):
        super().__init__()
        self.register_buffer("epsilon", torch.tensor(0.0))
        self.set_epsilon(epsilon)

    def set_epsilon(self, epsilon: float) -> None:
        if not 0 <= epsilon <= 1:
            raise ValueError(f"epsilon must be in [0, 1], got {epsilon!r}")
        self.epsilon.fill_(float(epsilon))

    def forward(self, logits: torch.Tensor) -> torch.Tensor:
        eps = self.epsilon.to(logits.dtype)
        return torch.logaddexp(torch.log1p(-eps) + torch.log_softmax(logits, -1),
                               torch.log(eps / logits.shape[-1]))


def _check_positive_int(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return value


def make_actor(
    n_agents: int,
    obs_dim: int,
    n_actions: int = 5,
    *,
    spec: NetworkSpec | None = None,
    share_params: bool = False,
    num_cells: int = 128,
    depth: int = 2,
    device: torch.device | str = "cpu",
    group: str = "agents",
    epsilon: float | None = None,
    compute_dtype: torch.dtype | None = None,
    replicas: int = 1,
) -> ProbabilisticActor:
    """Build the decentralised categorical actor used by :class:`~torchrl_damac.DAMACLoss`.

    Args:
        n_agents: number of agents ``n``.
        obs_dim: size ``o`` of one agent's observation.
        n_actions: number of discrete actions ``A`` (5 in MPE: no-op, -x, +x, -y, +y).
        spec: the network settings as one :class:`~torchrl_damac.modules.NetworkSpec` (its
            ``share_params``, ``num_cells``, ``depth``, ``device``, ``compute_dtype`` and ``replicas``), in
            place of those keywords.
        share_params: one network for all agents (``True``) or one per agent (``False``, default).
        num_cells: width of each hidden layer (128 in the paper).
        depth: number of hidden layers (2 in the paper).
        device: device of the parameters.
        group: name of the agent group in the tensordicts (``"agents"``).
        epsilon: if set, the logits are those of the epsilon-mixed policy ``(1 - eps) softmax + eps / A``
            (:class:`EpsilonMixedLogits`, reachable as ``actor.module[0].module[1]``), for COMA.
        compute_dtype: ``None`` (float32) or ``torch.bfloat16`` for the MLP's GEMMs and activations
            (float32 parameters and logits; see :class:`BatchedMultiAgentMLP`).
        replicas: independent copies of the actors side by side; the batch is then replica-major (see
            :class:`BatchedMultiAgentMLP`).

    Returns:
        A :class:`~torchrl.modules.ProbabilisticActor` that reads ``(group, "observation")`` float
        ``[*B, n, o]``, writes ``(group, "logits")`` float ``[*B, n, A]`` (unnormalised log pi_i), and
        ``(group, "action")`` int64 ``[*B, n]`` with ``(group, "action_log_prob")`` float ``[*B, n]``.
        Under ``ExplorationType.RANDOM`` (what a TorchRL ``Collector`` uses) actions are sampled;
        under ``DETERMINISTIC`` they are the argmax of the logits (evaluation).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> actor = make_actor(n_agents=3, obs_dim=18)
        >>> td = TensorDict({"agents": TensorDict({"observation": torch.randn(4, 3, 18)}, [4, 3])}, [4])
        >>> actor(td)["agents", "action"].shape
        torch.Size([4, 3])
    """
    spec = NetworkSpec.resolve(spec, "make_actor", share_params=share_params, num_cells=num_cells,
                               depth=depth, device=device, compute_dtype=compute_dtype, replicas=replicas)
    n_agents = _check_positive_int("n_agents", n_agents)
    obs_dim = _check_positive_int("obs_dim", obs_dim)
    n_actions = _check_positive_int("n_actions", n_actions)
    num_cells = _check_positive_int("num_cells", spec.num_cells)
    depth = _check_positive_int("depth", spec.depth)
    if not isinstance(spec.share_params, bool):
        raise TypeError(f"share_params must be a bool, got {spec.share_params!r}")
    device = torch.device(spec.device)
    policy_net = BatchedMultiAgentMLP(
        n_agent_inputs=obs_dim,
        n_agent_outputs=n_actions,
        n_agents=n_agents,
        centralized=False,  # decentralised execution: agent i sees o_i only
        share_params=spec.share_params,
        depth=depth,
        num_cells=num_cells,
        activation_class=nn.LeakyReLU,
        device=device,
        compute_dtype=spec.compute_dtype,
        replicas=spec.replicas,
    )
    if epsilon is not None:
        policy_net = nn.Sequential(policy_net, EpsilonMixedLogits(epsilon))
    logits_module = TensorDictModule(
        policy_net, in_keys=[(group, "observation")], out_keys=[(group, "logits")]
    )
    action_spec = Composite(
        {group: Composite(
            action=CategoricalSpec(n_actions, shape=(n_agents,), dtype=torch.int64, device=device),
            shape=(n_agents,), device=device,
        )},
        device=device,
    )
    return ProbabilisticActor(
        logits_module,
        in_keys=[(group, "logits")],
        out_keys=[(group, "action")],
        distribution_class=torch.distributions.Categorical,
        spec=action_spec,
        return_log_prob=True,
    )
