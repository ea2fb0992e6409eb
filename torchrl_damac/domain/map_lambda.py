"""Lambda for any environment: :class:`WallMapLambda`, the A* utility of Algorithm 2 computed on a
:class:`~torchrl_damac.domain.walls.WallMap` and written into the env's tensordicts.

It is :class:`~torchrl_damac.domain.transforms.AStarLambda` without our envs: the same grid, connectivity,
solvers and normalisation (:class:`~torchrl_damac.domain.fields.LambdaField`), with the agents'
positions and goals read from tensordict keys the user names, or from a small function for envs that
keep them inside the observation or in their simulator. A transform can hold several layouts on one
grid (walls that move between episodes, e.g. VMAS's ``passage``): :meth:`WallMapLambda.add_layout` and a
layout index per environment, still one gather per step.
"""
from __future__ import annotations

from typing import Callable

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Bounded, Composite
from torchrl.envs.transforms import Transform

from ..scenario import Scenario
from .fields import DEFAULT_MAX_TABLE_ENTRIES, LambdaField, Solver
from .walls import WallMap, as_wall_map

__all__ = ["PositionReader", "WallMapLambda"]

#: ``read(tensordict, env) -> (position [*B, n, 2], goal [*B, n, 2])``; ``env`` is the innermost base env
#: of the transform's container (``None`` when the transform is called outside an env)
PositionReader = Callable[[TensorDictBase, object], "tuple[torch.Tensor, torch.Tensor]"]


def _as_key(key: NestedKey) -> NestedKey:
    return key if isinstance(key, str) else tuple(key)


class WallMapLambda(Transform):
    """The A* utility lambda of DAMAC (Algorithm 2) for any environment whose walls a
    :class:`~torchrl_damac.domain.walls.WallMap` describes.

    For agent ``i`` at ``p_i`` with goal ``g_i``, ``lambda_i = 1 - (1 - floor) c(cell(p_i), cell(g_i)) /
    C_max`` (``floor = 1/2``: ``1 - c / (2 C_max)``), ``c`` the shortest-path cost on the map's occupancy
    grid and ``C_max`` the largest finite one (:mod:`torchrl_damac.domain.fields`). All costs are computed
    in the constructor; a step is one gather over ``[*B, n]``.

    Writes ``out_key`` ``[*B, n, 1]`` at reset and after every step (lambda(o_t) at the root of a
    transition, lambda(o_{t+1}) under ``"next"``); called directly (``forward``) on data with a
    ``"next"`` entry it writes both.

    Args:
        wall_map: the walls (a :class:`~torchrl_damac.envs.Scenario` is taken as its wall map).
        resolution: grid cell side; ``None`` (default): ``wall_map.cell_size``.
        connectivity, solver, max_table_entries, floor: as for
            :class:`~torchrl_damac.domain.transforms.AStarLambda`.
        position_key, goal_key: where positions and goals ``[*B, n, 2]`` (world coordinates) are read.
        read: instead of the keys, a function ``read(tensordict, env) -> (position, goal)``, both
            ``[*B, n, 2]`` (:data:`PositionReader`); ``env`` is the container's innermost base env, or
            ``None`` outside an env.
        shape_key: an observation entry ``[*B, n, ...]`` whose leading ``[*B, n]`` lambda's spec takes;
            default ``position_key`` (give one with ``read``, e.g. ``("agents", "observation")``).
        out_key: where lambda ``[*B, n, 1]`` is written.

    Raises:
        ValueError: a bad resolution, connectivity or solver, or a grid too large (as
            :class:`~torchrl_damac.domain.fields.LambdaField` raises them, ``TypeError`` for a solver of
            the wrong type); at reset, a goal inside a wall (:meth:`check_goals`).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> corridor = WallMap((0.0, 0.0, 3.0, 1.0), boxes=[(1.4, 0.0, 1.6, 0.6)], agent_radius=0.1,
        ...                    cell_size=0.1)
        >>> lam = WallMapLambda(corridor, position_key="pos", goal_key="goal", out_key="lambda")
        >>> td = TensorDict({"pos": torch.tensor([[[0.5, 0.3], [2.9, 0.5]]]),
        ...                  "goal": torch.tensor([[[2.5, 0.3], [2.9, 0.5]]])}, batch_size=[1])
        >>> lam(td)["lambda"].squeeze(-1)  # the second agent is at its goal
        tensor([[0.6390, 1.0000]])
    """

    def __init__(
        self,
        wall_map: WallMap | Scenario,
        resolution: float | None = None,
        connectivity: int = 8,
        solver: Solver = "dijkstra",
        position_key: NestedKey = ("agents", "position"),
        goal_key: NestedKey = ("agents", "goal"),
        read: PositionReader | None = None,
        shape_key: NestedKey | None = None,
        out_key: NestedKey = ("agents", "lambda"),
        max_table_entries: int = DEFAULT_MAX_TABLE_ENTRIES,
        floor: float = 0.5,
    ):
        if read is not None and not callable(read):
            raise TypeError(f"read must be a function read(tensordict, env) -> (position, goal), "
                            f"got {read!r}")
        position_key, goal_key, out_key = _as_key(position_key), _as_key(goal_key), _as_key(out_key)
        super().__init__(in_keys=[] if read is not None else [position_key, goal_key], out_keys=[out_key])
        self.position_key, self.goal_key, self.read = position_key, goal_key, read
        self.shape_key = _as_key(shape_key) if shape_key is not None else position_key
        self._options = dict(resolution=resolution, connectivity=connectivity, solver=solver,
                             max_table_entries=max_table_entries, floor=floor)
        self.fields: list[LambdaField] = []
        # a Scenario stays one: its field checks its routes and shares the cached table of its envs
        self.add_layout(wall_map if isinstance(wall_map, Scenario) else as_wall_map(wall_map))

    @property
    def out_key(self) -> NestedKey:
        return self.out_keys[0]

    @property
    def field(self) -> LambdaField:
        """The first layout's :class:`~torchrl_damac.domain.fields.LambdaField` (the only one, usually)."""
        return self.fields[0]

    @property
    def floor(self) -> float:
        return self.field.floor

    # ------------------------------------------------------------------ layouts
    def add_layout(self, wall_map: WallMap | Scenario) -> int:
        """Compute the lambda table of another layout on the same grid; returns its layout index.

        Raises:
            ValueError: the layout's grid (bounds, resolution) differs from the first layout's.
        """
        field = LambdaField(wall_map, **self._options)
        if self.fields:
            first = self.fields[0].grid
            grid = field.grid
            if (grid.origin, grid.resolution, grid.shape) != (first.origin, first.resolution, first.shape):
                raise ValueError(
                    f"layout {wall_map.name!r} has the grid origin {grid.origin}, resolution "
                    f"{grid.resolution}, shape {grid.shape}; every layout of a WallMapLambda must have the "
                    f"first one's {first.origin}, {first.resolution}, {first.shape} (same bounds and cell "
                    "size)"
                )
        self.fields.append(field)
        n_free = torch.tensor([f.grid.n_free for f in self.fields], dtype=torch.int64)
        device = self.lambda_tables.device if hasattr(self, "lambda_tables") else None
        # every layout's [n_free, n_free] table, flattened one after the other
        tables = [torch.from_numpy(f.lambda_table).reshape(-1) for f in self.fields]
        # one layout: a view of the field's cached table, shared by every env of the map (no copy)
        table = tables[0] if len(tables) == 1 else torch.cat(tables)
        self.register_buffer("lambda_tables", table.to(device))
        self.register_buffer("table_offsets", torch.cat(
            [torch.zeros(1, dtype=torch.int64), (n_free ** 2).cumsum(0)[:-1]]).to(device))
        self.register_buffer("n_free", n_free.to(device))  # [K]
        self.register_buffer("nearest_free", torch.stack(  # [K, ny * nx]
            [torch.as_tensor(f.grid.nearest_free, dtype=torch.int64) for f in self.fields]).to(device))
        self.register_buffer("cell_blocked", torch.stack(  # [K, ny * nx]
            [torch.as_tensor(~f.grid.free.reshape(-1)) for f in self.fields]).to(device))
        return len(self.fields) - 1

    @property
    def n_layouts(self) -> int:
        return len(self.fields)

    # ------------------------------------------------------------------ lookup
    def _cells(self, xy: torch.Tensor) -> torch.Tensor:
        """Flat cell index ``[*B, n]`` of points ``[*B, n, 2]`` (clamped to the grid; the arithmetic of
        :meth:`GridIndex.free_index <torchrl_damac.domain.fields.GridIndex.free_index>`)."""
        grid = self.field.grid
        (x0, y0), h, (ny, nx) = grid.origin, grid.resolution, grid.shape
        col = xy[..., 0].sub(x0).div_(h).long().clamp_(0, nx - 1)
        row = xy[..., 1].sub(y0).div_(h).long().clamp_(0, ny - 1)
        return row.mul_(nx).add_(col)

    def lookup(self, position: torch.Tensor, goal: torch.Tensor, layout: torch.Tensor | None = None):
        """Lambda ``[*B, n]`` for positions and goals ``[*B, n, 2]``, on their device and in their dtype.

        Args:
            layout: int64 ``[*B]``, each environment's layout index (:meth:`add_layout`); ``None``: 0.
        """
        if position.shape != goal.shape or position.shape[-1:] != (2,):
            raise ValueError(
                f"positions and goals must both have shape [*B, n, 2], got {list(position.shape)} and "
                f"{list(goal.shape)}"
            )
        device = position.device
        buffers = (self.lambda_tables, self.table_offsets, self.n_free, self.nearest_free)
        tables, offsets, n_free, nearest = (t.to(device) for t in buffers)
        if layout is None:
            layout = torch.zeros(position.shape[:-2], dtype=torch.int64, device=device)
        layout = layout.to(device).unsqueeze(-1).expand(position.shape[:-1])  # [*B, n]
        p = nearest[layout, self._cells(position)]
        g = nearest[layout, self._cells(goal)]
        return tables[offsets[layout] + g * n_free[layout] + p].to(position.dtype)

    def check_goals(self, goal: torch.Tensor, layout: torch.Tensor | None = None) -> None:
        """Raise ``ValueError`` if a goal ``[*B, n, 2]`` lies in a blocked cell: inside a wall inflated by
        the agent radius, where no agent centre can be (its lambda would be that of the nearest free
        cell). Run at every reset."""
        cells = self._cells(goal)
        if layout is None:
            layout = torch.zeros(goal.shape[:-2], dtype=torch.int64, device=goal.device)
        layout = layout.to(goal.device).unsqueeze(-1).expand(goal.shape[:-1])
        blocked = self.cell_blocked.to(goal.device)[layout, cells]
        if bool(blocked.any()):
            where = tuple(int(i) for i in torch.nonzero(blocked)[0])
            field = self.fields[int(layout[where])]
            wall_map, xy = field.scenario, [round(float(v), 4) for v in goal[where]]
            row, col = divmod(int(cells[where]), field.grid.shape[1])
            raise ValueError(
                f"the goal {tuple(xy)} of agent {where[-1]} (batch index {where[:-1]}) lies inside a wall of "
                f"map {wall_map.name!r}: its {field.grid.describe_cell(row, col)} is covered by the walls "
                f"inflated by the agent radius {wall_map.agent_radius:g}, where no agent centre can be; "
                "goals must lie in free space (move the goal, or check the map's walls and agent_radius)"
            )

    # ------------------------------------------------------------------ TorchRL
    def base_env(self):
        """The innermost base env of this transform's container, or ``None`` outside an env."""
        try:
            env = self.container
        except ValueError:
            return None
        while env is not None and getattr(env, "base_env", env) is not env:
            env = env.base_env
        return env

    def read_positions(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        """``(position, goal)`` ``[*B, n, 2]`` of the agents in ``tensordict`` (keys or ``read``)."""
        if self.read is not None:
            return self.read(tensordict, self.base_env())
        return tensordict.get(self.position_key), tensordict.get(self.goal_key)

    def layout_of(self, tensordict: TensorDictBase) -> torch.Tensor | None:
        """Each environment's layout index ``[*B]`` (``None``: all use layout 0). Subclasses with moving
        walls override it."""
        return None

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        position, goal = self.read_positions(next_tensordict)
        self.write_lambda(next_tensordict, position, goal)
        return next_tensordict

    def write_lambda(self, tensordict: TensorDictBase, position: torch.Tensor, goal: torch.Tensor) -> None:
        """Set lambda, ``[*batch, n_agents, 1]``, under ``out_key`` from positions and goals ``[*batch,
        n_agents, 2]``; subclasses that write more (VMAS's positions) extend it."""
        lam = self.lookup(position, goal, self.layout_of(tensordict))
        tensordict.set(self.out_key, lam.unsqueeze(-1))

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        _, goal = self.read_positions(tensordict_reset)
        self.check_goals(goal, self.layout_of(tensordict_reset))
        return self._call(tensordict_reset)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Write lambda at the root and, when present, under ``"next"`` (replay-buffer data)."""
        self._call(tensordict)
        if "next" in tensordict.keys():
            self._call(tensordict.get("next"))
        return tensordict

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        like = observation_spec[self.shape_key]
        observation_spec[self.out_key] = Bounded(  # lambda in [floor, 1]: floor at the largest path cost
            low=float(self.floor), high=1.0, shape=(*like.shape[:-1], 1),
            dtype=like.dtype if like.dtype.is_floating_point else torch.float32,
            device=like.device,
        )
        return observation_spec
