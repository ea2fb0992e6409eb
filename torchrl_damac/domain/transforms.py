"""The domain knowledge as TorchRL transforms: :class:`AStarLambda` writes lambda,
:class:`LambdaRewardShaping` adds ``beta * lambda`` to the reward so that any TorchRL loss can use the
same knowledge ("X + lambda").
"""
from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.envs.transforms import Transform

from ..scenario import Scenario, get_scenario
from .fields import DEFAULT_MAX_TABLE_ENTRIES, Solver
from .map_lambda import WallMapLambda

__all__ = ["AStarLambda", "LambdaRewardShaping"]


def _as_key(key: NestedKey) -> NestedKey:
    return key if isinstance(key, str) else tuple(key)


class AStarLambda(WallMapLambda):
    """The A* utility lambda of DAMAC (paper Algorithm 2) as an observation transform.

    For each agent, lambda is the normalised shortest-path cost from the grid cell of its position
    to the grid cell of its goal, on a coarse occupancy grid of the scenario that ignores the other
    agents (:mod:`torchrl_damac.domain.grid`):

    .. math::

        \\lambda_i = 1 - \\frac{c(\\mathrm{cell}(p_i), \\mathrm{cell}(g_i))}{2 C_{max}} \\in [1/2, 1]

    with ``C_max`` the largest finite path cost between two free cells of the scenario (our reading
    of Algorithm 2, see :mod:`torchrl_damac.domain.fields`): 1 at the goal cell, strictly
    decreasing with the path cost. All costs are precomputed in the constructor (every free cell as
    a potential goal), so a step costs one gather over ``[*B, n]``, on the env's device.

    Writes ``out_key`` (default ``("agents", "lambda")``) ``[*B, n, 1]`` at reset and after every
    step, so collected transitions hold lambda(o_t) at the root and lambda(o_{t+1}) under
    ``"next"``. Called directly (``forward``, e.g. as a replay-buffer transform) on data that has a
    ``"next"`` entry it writes both.

    Args:
        scenario: the :class:`~torchrl_damac.envs.Scenario` (or its registered name) of the env.
        resolution: grid cell side in world units; ``None`` (default) uses ``scenario.cell_size``,
            the map's own cell (0.25 = about 1.7 agent diameters in both paper maps).
        connectivity: 8 (default; diagonal moves cost ``sqrt(2) h``, no corner cutting) or 4.
        solver: ``"dijkstra"`` (default: A* with a zero heuristic, all cells at once), ``"bfs"``
            (unit step costs) or a callable ``(free_mask [ny, nx] bool, goal (row, col)) -> cost
            grid [ny, nx]`` (``inf`` where unreachable).
        position_key, goal_key: where the agents' positions and goals ``[*B, n, 2]`` are read.
        out_key: where lambda ``[*B, n, 1]`` is written.
        max_table_entries: refuse grids whose ``n_free ** 2`` lambda table is larger.
        floor: lambda at the largest path cost, in ``[0, 1)``: ``lambda = 1 - (1 - floor) c / C_max``.
            1/2 (default) is Algorithm 2's ``1 - c / (2 C_max)``; 0 spreads lambda over ``[0, 1]``.

    Raises:
        ValueError, TypeError: bad resolution/connectivity/solver, a blocked spawn or goal cell, or a
        goal unreachable from its spawn area (the message names the cells and the wall between).

    Examples:
        >>> from torchrl.envs import TransformedEnv
        >>> from torchrl_damac import make_env
        >>> env = make_env("bottleneck", num_envs=4, seed=0)
        >>> env = TransformedEnv(env, AStarLambda(env.scenario))
        >>> td = env.reset()
        >>> td["agents", "lambda"].shape
        torch.Size([4, 3, 1])
        >>> bool(((td["agents", "lambda"] > 0) & (td["agents", "lambda"] <= 1)).all())
        True
    """

    def __init__(
        self,
        scenario: Scenario | str,
        resolution: float | None = None,
        connectivity: int = 8,
        solver: Solver = "dijkstra",
        position_key: NestedKey = ("agents", "position"),
        goal_key: NestedKey = ("agents", "goal"),
        out_key: NestedKey = ("agents", "lambda"),
        max_table_entries: int = DEFAULT_MAX_TABLE_ENTRIES,
        floor: float = 0.5,
    ):
        # the field of the Scenario itself (not of its WallMap): its routes are checked, and every env and
        # figure of the scenario shares one cached table
        super().__init__(get_scenario(scenario), resolution, connectivity, solver, position_key=position_key,
                         goal_key=goal_key, out_key=out_key, max_table_entries=max_table_entries, floor=floor)

    @property
    def lambda_table(self) -> torch.Tensor:
        """The ``[n_free, n_free]`` table, ``lambda_table[g, p]`` (a view of the field's, not a copy)."""
        n = int(self.n_free[0])
        return self.lambda_tables[: n * n].view(n, n)

    def set_container(self, container) -> None:
        """TorchRL's, then a check that the env's scenario (``env.scenario``, if it has one) has the layout
        this transform's lambda table was computed for: another layout would get wrong values silently."""
        super().set_container(container)
        theirs = getattr(self.base_env(), "scenario", None)
        if isinstance(theirs, Scenario):
            self.check_scenario(theirs)

    def check_scenario(self, scenario: Scenario) -> None:
        """Raise ``ValueError`` naming both scenarios if ``scenario``'s bounds, walls or agent radius (what
        the lambda table depends on; the agent count, episode length, routes and rewards change no value)
        differ from those of the scenario this transform was built for."""
        ours = self.field.scenario
        differences = [f"{name} {getattr(ours, name)} vs {getattr(scenario, name)}"
                       for name in ("bounds", "agent_radius")
                       if getattr(ours, name) != getattr(scenario, name)]
        if sorted(ours.wall_boxes) != sorted(scenario.wall_boxes):
            differences.append(f"walls ({len(ours.wall_boxes)} vs {len(scenario.wall_boxes)} boxes, "
                               "not the same)")
        if differences:
            raise ValueError(
                f"AStarLambda was built for scenario {ours.name!r} but the env it is applied to has scenario "
                f"{scenario.name!r}, with other {', '.join(differences)}: its lambda table would give wrong "
                "values there; build it from the env's scenario: AStarLambda(env.scenario, ...)"
            )

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        # the scenario's goal areas were checked free when the field was built (check_routes)
        return self._call(tensordict_reset)


class LambdaRewardShaping(Transform):
    """Adds the domain-knowledge utility to the reward: ``r_i <- r_i + beta * lambda_i`` (paper eq. 4).

    This is how the knowledge reaches losses that know nothing of lambda (MADDPG, MAPPO, QMIX...):
    ``TransformedEnv(env, Compose(AStarLambda(scenario), LambdaRewardShaping(beta=1.0)))``. The
    reward is changed in place (no new reward key, so ``env.reward_key`` stays unique).

    Args:
        beta: weight of the utility, ``>= 0`` (``beta = 0`` recovers the RL reward).
        lambda_key: where :class:`AStarLambda` (placed before this transform) wrote lambda.
        reward_key: the reward to shape, same shape as lambda (``[*B, n, 1]``).
        reading: ``"next"`` (default) adds lambda(o_{t+1}), the utility of where the action led,
            like an MPE reward computed after the physics step; ``"current"`` adds lambda(o_t), read
            at the root (Algorithm 1's literal reading); ``"potential"`` adds
            ``gamma * lambda(o_{t+1}) * (1 - terminated) - lambda(o_t)``, potential-based shaping (Ng,
            Harada and Russell, ICML 1999), which leaves the optimal policies unchanged: the other two pay
            for every step spent where lambda is high, not only for getting there.
        gamma: the discount of ``"potential"`` (the learner's own, so that the shaping telescopes).
        terminated_key: under ``"next"``, the flag that ends the potential (``[*B, 1]`` or ``[*B, n, 1]``).

    Called directly (``forward``, e.g. on replay-buffer data) it shapes ``("next", reward_key)``
    with ``("next", lambda_key)`` and / or the root ``lambda_key``; data must not be shaped twice.
    """

    READINGS = ("next", "current", "potential")

    def __init__(
        self,
        beta: float = 1.0,
        lambda_key: NestedKey = ("agents", "lambda"),
        reward_key: NestedKey = ("agents", "reward"),
        reading: str = "next",
        gamma: float | None = None,
        terminated_key: NestedKey = "terminated",
    ):
        if (isinstance(beta, bool) or not isinstance(beta, (int, float))
                or not (math.isfinite(beta) and beta >= 0)):
            raise ValueError(
                f"beta must be a finite number >= 0 (weight of lambda in the reward), got {beta!r}"
            )
        if reading not in self.READINGS:
            raise ValueError(f"reading must be one of {list(self.READINGS)}, got {reading!r}")
        if reading == "potential" and (isinstance(gamma, bool) or not isinstance(gamma, (int, float))
                                       or not 0 <= gamma <= 1):
            raise ValueError(f"reading='potential' needs the learner's discount gamma in [0, 1], got "
                             f"gamma={gamma!r}")
        lambda_key, reward_key = _as_key(lambda_key), _as_key(reward_key)
        super().__init__(in_keys=[lambda_key], out_keys=[reward_key])
        self.beta = float(beta)
        self.reading = reading
        self.gamma = None if gamma is None else float(gamma)
        self.terminated_key = _as_key(terminated_key)

    @property
    def lambda_key(self) -> NestedKey:
        return self.in_keys[0]

    @property
    def reward_key(self) -> NestedKey:
        return self.out_keys[0]

    def _lambda(self, source: TensorDictBase) -> torch.Tensor:
        lam = source.get(self.lambda_key, None)
        if lam is None:
            raise KeyError(
                f"LambdaRewardShaping: {self.lambda_key!r} not found; put AStarLambda before this transform "
                f"(Compose(AStarLambda(scenario), LambdaRewardShaping(beta)))"
            )
        return lam

    def _shape(self, root: TensorDictBase, next_td: TensorDictBase) -> None:
        """``reward += beta * bonus`` in ``next_td``; the bonus reads lambda where :attr:`reading` says."""
        if self.reading == "next":
            bonus = self._lambda(next_td)
        elif self.reading == "current":
            bonus = self._lambda(root)
        else:  # potential: gamma * Phi(o') - Phi(o), Phi(o') = 0 once the episode has terminated
            lam_next = self._lambda(next_td)
            alive = ~next_td.get(self.terminated_key)
            while alive.ndim < lam_next.ndim:  # a root flag [*B, 1] over the agents [*B, n, 1]
                alive = alive.unsqueeze(-2)
            bonus = self.gamma * lam_next * alive - self._lambda(root)
        reward = next_td.get(self.reward_key)
        if reward.shape != bonus.shape:
            raise ValueError(
                f"reward {self.reward_key!r} has shape {list(reward.shape)} "
                f"but lambda {self.lambda_key!r} has "
                f"shape {list(bonus.shape)}; they must match"
            )
        next_td.set(self.reward_key, reward + self.beta * bonus)

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        if self.reading != "next":
            raise RuntimeError(
                f"LambdaRewardShaping(reading={self.reading!r}) needs the root data; it runs in _step only"
            )
        self._shape(next_tensordict, next_tensordict)
        return next_tensordict

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        self._shape(tensordict, next_tensordict)
        return next_tensordict

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Shape ``("next", reward_key)`` of a batch of transitions in place."""
        self._shape(tensordict, tensordict.get("next"))
        return tensordict
