"""Lambda (Algorithm 2) for VMAS tasks inside TorchRL's ``VmasEnv``.

VMAS is optional: ``pip install "torchrl_damac[vmas]"``. This module imports it only when one of its
functions is called (an ``ImportError`` then says what to install).

* :func:`vmas_wall_map`: a VMAS world's walls as a :class:`~torchrl_damac.domain.walls.WallMap`.
* :class:`VmasLambda`: the transform; it reads the agents' positions and goals from the simulator at
  reset and after every step and writes ``(group, "lambda")`` ``[B, n, 1]``.
* :func:`make_vmas_env`: ``VmasEnv(scenario, ...)`` with a :class:`VmasLambda` appended.
* :func:`vmas_lambda_figure`: VMAS's own render beside lambda over the map's walls.

From a VMAS world to a wall map:

* Walls are the landmarks that collide and do not move (``collide=True``, ``movable=False``): ``Line``
  (length along its rotation), ``Box`` (``length`` along its rotation, ``width`` across) and ``Sphere``
  (its bounding square, a little more than the disc, so a narrow gap between discs may close). Goal
  markers (``collide=False``), the removed blocks of ``passage`` (``collide=False`` too) and movable
  objects (packages, joints) are not walls. VMAS keeps a disc agent's centre ``LINE_MIN_DIST``
  (``vmas.simulator.utils``) farther from lines and boxes than its radius, so lines and boxes grow by
  that margin on each side (a line becomes a segment ``2 * LINE_MIN_DIST`` thick). Like every wall of a
  wall map they are then inflated by the agent radius as rectangles, which covers VMAS's rounded
  contact region around their ends and corners.
* The agent radius is the largest agent's (a ``Sphere``'s radius, or a box agent's circumscribed
  radius); pass ``agent_radius=`` to choose another.
* Bounds: with ``world.x_semidim`` / ``y_semidim`` set, VMAS clamps agent centres to ``[-semidim,
  semidim]``, so the bounds are ``semidim + agent_radius`` on each side (the wall map's centres keep
  ``agent_radius`` inside them); along an axis without a semidim, the walls' extent (over all envs).
* Cell size: by default one agent diameter (the paper's coarse grid is about 1.7 diameters), or less
  where a thin wall needs it (:meth:`~torchrl_damac.domain.walls.WallMap.max_cell_size`).
* Goals: each agent's ``goal`` attribute (the landmark VMAS's navigation-like scenarios set:
  ``give_way``, ``multi_give_way``, ``passage``, ``navigation``...); ``goal_attr=`` names another. A
  scenario whose agents have none (``joint_passage``, whose goal is the joint's) gets an error: give
  ``WallMapLambda(vmas_wall_map(env), read=...)`` your own reader then.

Walls that move between episodes (``passage`` draws where its gap is at every reset, per environment)
are read again at every reset: each distinct layout gets its own lambda table (computed once, up to
``max_layouts``) and each environment its layout index, so a step is still one gather.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Unbounded

from ..domain.fields import DEFAULT_MAX_TABLE_ENTRIES, Solver
from ..domain.map_lambda import WallMapLambda
from ..domain.walls import Segment, WallMap
from ..scenario import Box

__all__ = ["INSTALL_HINT", "VmasLambda", "make_vmas_env", "vmas_lambda_figure", "vmas_wall_map",
           "write_vmas_lambda_figures"]

INSTALL_HINT = 'pip install "torchrl_damac[vmas]"'
#: decimals kept of VMAS's float32 positions and rotations (float32 holds about 7 significant digits)
DIGITS = 6


def _vmas():
    """``(vmas.simulator.core, LINE_MIN_DIST)``, or an ImportError naming what to install."""
    try:
        from vmas.simulator import core
        from vmas.simulator.utils import LINE_MIN_DIST
    except ImportError as err:
        raise ImportError(
            f"torchrl_damac.integrations.vmas needs VMAS, which is not installed ({err}); install it with "
            f"{INSTALL_HINT} (or pip install 'vmas>=1.5,<1.6')"
        ) from err
    return core, float(LINE_MIN_DIST)


def _simulator(env):
    """The VMAS ``Environment`` of TorchRL's ``VmasEnv`` / ``VmasWrapper`` (inside any ``TransformedEnv``),
    or ``env`` itself if it is one."""
    inner = env
    while getattr(inner, "base_env", inner) is not inner:
        inner = inner.base_env
    simulator = getattr(inner, "_env", inner)
    if not (hasattr(simulator, "world") and hasattr(simulator, "scenario")):
        raise TypeError(
            "expected TorchRL's VmasEnv or VmasWrapper (or a TransformedEnv around one) or a VMAS "
            f"Environment, got {type(env).__name__}"
        )
    return simulator


def _scenario_name(env) -> str:
    """The scenario's name: TorchRL's ``scenario_name``, else its module's (VMAS loads its scenario files
    under an empty module name), else its class name."""
    name = getattr(_torchrl_env(env), "scenario_name", None)
    if isinstance(name, str) and name:
        return name
    scenario = _simulator(env).scenario
    return type(scenario).__module__.rsplit(".", 1)[-1] or type(scenario).__name__


def _wall_indices(world) -> list[int]:
    """Indices in ``world.landmarks`` of the walls: colliding, unmovable lines, boxes and spheres."""
    core, _ = _vmas()
    shapes = (core.Line, core.Box, core.Sphere)
    return [k for k, landmark in enumerate(world.landmarks)
            if landmark.collide and not landmark.movable and isinstance(landmark.shape, shapes)]


def _agent_radius(agents) -> float:
    core, _ = _vmas()
    return max(a.shape.radius if isinstance(a.shape, core.Sphere) else a.shape.circumscribed_radius()
               for a in agents)


def _walls_at(world, walls: Sequence[int], env_index: int) -> tuple[list[Box], list[Segment]]:
    """The walls of environment ``env_index``, lines and boxes grown by VMAS's contact margin: axis-aligned
    boxes (boxes at quarter turns, spheres' bounding squares) and segments (lines, rotated boxes)."""
    core, margin = _vmas()
    boxes, segments = [], []
    for k in walls:
        landmark = world.landmarks[k]
        # VMAS keeps float32: 0.2 comes back 0.20000000298; rounded to 1e-6 the map has VMAS's numbers
        centre = tuple(round(float(v), DIGITS) for v in landmark.state.pos[env_index])
        rotation = round(float(landmark.state.rot[env_index, 0]), DIGITS)
        shape = landmark.shape
        if isinstance(shape, core.Line):
            segments.append(Segment(centre, shape.length + 2 * margin, rotation, 2 * margin))
            continue
        if isinstance(shape, core.Sphere):  # VMAS's disc-disc contacts have no margin
            side, rotation = 2 * shape.radius, 0.0
            seg = Segment(centre, side, rotation, side)
        else:
            seg = Segment(centre, shape.length + 2 * margin, rotation, shape.width + 2 * margin)
        box = seg.axis_box()
        if box is None:
            segments.append(seg)
        else:
            boxes.append(box)
    return boxes, segments


def _wall_state(world, walls: Sequence[int]) -> torch.Tensor:
    """Every wall's ``(x, y, rotation)`` per environment, ``[B, 3 W]`` (``[B, 0]`` without walls)."""
    parts = [torch.cat([world.landmarks[k].state.pos, world.landmarks[k].state.rot], dim=-1) for k in walls]
    return torch.cat(parts, dim=-1) if parts else torch.zeros(world.batch_dim, 0, device=world.device)


def _layouts(world, walls: Sequence[int]) -> tuple[torch.Tensor, torch.Tensor, list[int]]:
    """``(distinct wall states [K, 3 W], layout of each environment [B], first environment of each)``."""
    state = _wall_state(world, walls).cpu()
    if state.shape[1] == 0:  # no walls: one layout
        return state[:1], torch.zeros(len(state), dtype=torch.int64), [0]
    distinct, inverse = torch.unique(state, dim=0, return_inverse=True)
    first = torch.full((len(distinct),), len(inverse), dtype=torch.int64)
    first = first.scatter_reduce(0, inverse, torch.arange(len(inverse)), reduce="amin")
    return distinct, inverse, first.tolist()


def _extent(world, walls: Sequence[int]) -> np.ndarray | None:
    """``(x_min, y_min, x_max, y_max)`` of every wall over every environment, or ``None`` without walls."""
    corners = []
    for env_index in _layouts(world, walls)[2]:  # once per distinct layout, at construction
        boxes, segments = _walls_at(world, walls, env_index)
        corners += [np.array([(b[0], b[1]), (b[2], b[3])]) for b in boxes] + [s.corners() for s in segments]
    if not corners:
        return None
    pts = np.concatenate(corners)
    return np.concatenate([pts.min(0), pts.max(0)])


def _map_bounds(world, walls, radius: float, scenario: str) -> Box:
    extent = _extent(world, walls)
    lo, hi = [0.0, 0.0], [0.0, 0.0]
    for axis, semidim in enumerate((world.x_semidim, world.y_semidim)):
        if semidim is not None:
            lo[axis], hi[axis] = -semidim - radius, semidim + radius
        elif extent is not None:
            lo[axis], hi[axis] = extent[axis], extent[axis + 2]
        else:
            raise ValueError(
                f"VMAS scenario {scenario!r} has neither walls nor world.{'xy'[axis]}_semidim: the wall map "
                "has no bounds; pass bounds=(x_min, y_min, x_max, y_max)"
            )
    return (lo[0], lo[1], hi[0], hi[1])


def _default_cell_size(radius: float, segments_limit: float) -> float:
    """One agent diameter, or the segments' limit if finer, rounded down to 3 significant digits."""
    h = min(2 * radius, segments_limit)
    step = 10.0 ** (math.floor(math.log10(h)) - 2)
    return math.floor(h / step + 1e-9) * step


def vmas_wall_map(env, *, env_index: int = 0, agent_radius: float | None = None,
                  cell_size: float | None = None, bounds: Box | None = None,
                  name: str | None = None) -> WallMap:
    """The walls of one environment of a VMAS world as a :class:`~torchrl_damac.domain.walls.WallMap`
    (the rules are in the module docstring).

    Args:
        env: TorchRL's ``VmasEnv`` / ``VmasWrapper`` (or a ``TransformedEnv`` around one), or a VMAS
            ``Environment``.
        env_index: which of the batched environments (walls may differ between them).
        agent_radius: default: the largest agent's.
        cell_size: default: one agent diameter, finer if a thin wall needs it.
        bounds: default: from the semidims, else the walls' extent.
        name: default: the scenario's name.
    """
    return _wall_map(_simulator(env).world, _scenario_name(env), env_index, agent_radius, cell_size, bounds,
                     name)


def _wall_map(world, scenario: str, env_index: int, agent_radius, cell_size, bounds, name) -> WallMap:
    walls = _wall_indices(world)
    radius = _agent_radius(world.agents) if agent_radius is None else float(agent_radius)
    if bounds is None:
        bounds = _map_bounds(world, walls, radius, scenario)
    boxes, segments = _walls_at(world, walls, env_index)
    wall_map = WallMap(bounds, boxes=boxes, segments=segments, agent_radius=radius, cell_size=1.0,
                       name=name or scenario)
    if cell_size is None:
        cell_size = _default_cell_size(radius, wall_map.max_cell_size())
    return wall_map.replace(cell_size=cell_size)


class VmasLambda(WallMapLambda):
    """Algorithm 2's lambda for a VMAS task in TorchRL's ``VmasEnv``, read from the simulator.

    At reset and after every step it stacks the group's agents' ``state.pos`` and their goals'
    ``state.pos`` (``[B, n, 2]``; one ``torch.stack`` over the group's agents, which VMAS keeps as one
    tensor each) and writes ``(group, "lambda")`` ``[B, n, 1]`` by one gather. At every reset it also
    reads the walls' positions and rotations (``[B, 3 W]``), so tasks whose walls move between episodes
    keep correct tables (module docstring). Outside an env (``forward`` on stored data) there is no
    simulator to read: the collected data already holds lambda.

    Args:
        env: the ``VmasEnv`` this transform will be appended to (its world gives the walls; once appended
            it reads the env it is in).
        group: the agent group of ``env.group_map`` (default: the only one).
        goal_attr: the attribute of each agent that holds its goal entity (``agent.goal`` by default).
        agent_radius, cell_size, bounds: as for :func:`vmas_wall_map`.
        connectivity, solver, max_table_entries, floor: as for
            :class:`~torchrl_damac.domain.transforms.AStarLambda`.
        out_key: default ``(group, "lambda")``.
        max_layouts: refuse to hold more distinct wall layouts (each has its own table).
        write_positions: also write the agents' positions and goals, ``(group, "position")`` and
            ``(group, "goal")`` ``[B, n, 2]`` (what the training app's evaluation, heatmaps and GIFs read,
            as our own envs write them).

    Raises:
        ValueError: an unknown group, agents without a goal, a goal inside a wall, more than
            ``max_layouts`` layouts, or a bad grid (as :class:`~torchrl_damac.domain.fields.LambdaField`).
        ImportError: VMAS is not installed.
    """

    def __init__(
        self,
        env,
        *,
        group: str | None = None,
        goal_attr: str = "goal",
        agent_radius: float | None = None,
        cell_size: float | None = None,
        bounds: Box | None = None,
        connectivity: int = 8,
        solver: Solver = "dijkstra",
        out_key: NestedKey | None = None,
        max_table_entries: int = DEFAULT_MAX_TABLE_ENTRIES,
        floor: float = 0.5,
        max_layouts: int = 64,
        write_positions: bool = False,
    ):
        simulator = _simulator(env)
        world, scenario = simulator.world, _scenario_name(env)
        groups = (getattr(_torchrl_env(env), "group_map", None)
                  or {"agents": [a.name for a in simulator.agents]})
        if group is None:
            if len(groups) != 1:
                raise ValueError(f"VMAS scenario {scenario!r} has the agent groups {sorted(groups)}; pass "
                                 "group= to choose one (one VmasLambda per group)")
            group = next(iter(groups))
        if group not in groups:
            raise ValueError(f"unknown agent group {group!r} of VMAS scenario {scenario!r}; its groups are "
                             f"{sorted(groups)}")
        names = [a.name for a in world.agents]
        agents = [names.index(name) for name in groups[group]]
        missing = [names[i] for i in agents if getattr(world.agents[i], goal_attr, None) is None]
        if missing:
            raise ValueError(
                f"VMAS scenario {scenario!r}: agent(s) {missing} have no {goal_attr!r} attribute, so "
                f"VmasLambda cannot tell their goals (it reads agent.{goal_attr}.state.pos; tested with "
                "give_way, multi_give_way and passage); pass goal_attr= to name the attribute that holds "
                "each agent's goal entity, or use WallMapLambda(vmas_wall_map(env), read=your_reader)"
            )
        walls = _wall_indices(world)
        radius = _agent_radius(world.agents) if agent_radius is None else float(agent_radius)
        if bounds is None:
            bounds = _map_bounds(world, walls, radius, scenario)
        self._geometry = dict(agent_radius=radius, cell_size=cell_size, bounds=bounds)
        first_env = _layouts(world, walls)[2]
        first = _wall_map(world, scenario, first_env[0], name=scenario, **self._geometry)
        self._geometry["cell_size"] = first.cell_size
        out_key = (group, "lambda") if out_key is None else out_key
        super().__init__(first, connectivity=connectivity, solver=solver, shape_key=(group, "observation"),
                         out_key=out_key, max_table_entries=max_table_entries, floor=floor)
        self.in_keys = []  # read from the simulator, not from the tensordict
        self.group, self.goal_attr, self.scenario_name = group, goal_attr, scenario
        self.max_layouts = max_layouts
        self.write_positions = bool(write_positions)
        self.position_key, self.goal_key = (group, "position"), (group, "goal")
        self._agents, self._walls, self._world = agents, walls, world
        # layout 0 is the first distinct one's; the others are computed by refresh_layouts
        self._layouts: dict[tuple, int] = {tuple(_wall_state(world, walls)[first_env[0]].cpu().tolist()): 0}
        self.to(world.device)  # the tables where the simulator's positions are
        self.refresh_layouts(world)

    # ------------------------------------------------------------------ the simulator
    def world(self):
        """The VMAS world of the env this transform is in (the constructor's env until appended)."""
        env = self.base_env()
        return self._world if env is None else _simulator(env).world

    def read_positions(self, tensordict: TensorDictBase | None) -> tuple[torch.Tensor, torch.Tensor]:
        """The group's positions and goals ``[B, n, 2]``, from the simulator (``tensordict`` is not read)."""
        agents = self.world().agents
        position = torch.stack([agents[i].state.pos for i in self._agents], dim=-2)
        goal = torch.stack([getattr(agents[i], self.goal_attr).state.pos for i in self._agents], dim=-2)
        return position, goal

    def refresh_layouts(self, world=None) -> torch.Tensor:
        """Read the walls of every environment, compute the table of any new layout, and set each
        environment's layout index (``env_layout`` ``[B]``, returned). Called at every reset."""
        world = self.world() if world is None else world
        distinct, inverse, first_env = _layouts(world, self._walls)
        index = []
        for k, row in enumerate(distinct):  # one pass per distinct layout, not per environment
            key = tuple(row.tolist())
            if key not in self._layouts:
                if len(self._layouts) >= self.max_layouts:
                    raise ValueError(
                        f"VMAS scenario {self.scenario_name!r} has drawn more than max_layouts = "
                        f"{self.max_layouts} distinct wall layouts (each needs its own lambda table); pass a "
                        "larger max_layouts= to VmasLambda"
                    )
                wall_map = _wall_map(world, self.scenario_name, first_env[k], name=self.scenario_name,
                                     **self._geometry)
                self._layouts[key] = self.add_layout(wall_map)
            index.append(self._layouts[key])
        layout = torch.tensor(index, dtype=torch.int64)[inverse]
        self.register_buffer("env_layout", layout.to(self.lambda_tables.device))
        return layout

    # ------------------------------------------------------------------ the transform
    def layout_of(self, tensordict: TensorDictBase) -> torch.Tensor:
        return self.env_layout

    def write_lambda(self, tensordict: TensorDictBase, position: torch.Tensor, goal: torch.Tensor) -> None:
        super().write_lambda(tensordict, position, goal)
        if self.write_positions:  # fresh tensors (torch.stack), not views of the simulator's state
            tensordict.set(self.position_key, position)
            tensordict.set(self.goal_key, goal)

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        self.refresh_layouts()
        return super()._reset(tensordict, tensordict_reset)

    def transform_observation_spec(self, observation_spec):
        observation_spec = super().transform_observation_spec(observation_spec)
        if self.write_positions:
            like = observation_spec[self.shape_key]
            for key in (self.position_key, self.goal_key):
                observation_spec[key] = Unbounded(shape=(*like.shape[:-1], 2), dtype=torch.float32,
                                                  device=like.device)
        return observation_spec

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        raise RuntimeError(
            "VmasLambda reads VMAS's simulator, so it runs inside the env (at reset and step); data "
            f"collected from the env already holds lambda under {self.out_key!r}"
        )


def _torchrl_env(env):
    """TorchRL's VmasWrapper inside ``env`` (``None`` for a bare VMAS Environment)."""
    inner = env
    while getattr(inner, "base_env", inner) is not inner:
        inner = inner.base_env
    return inner if hasattr(inner, "_env") else None


def make_vmas_env(scenario: str, num_envs: int = 1, *, device="cpu", seed: int | None = None,
                  continuous_actions: bool = True, max_steps: int | None = None,
                  lambda_kwargs: dict | None = None, **scenario_kwargs):
    """``TransformedEnv(VmasEnv(scenario, ...), VmasLambda(...))``: a VMAS task with lambda in its data.

    Args:
        scenario: a VMAS scenario name (``"give_way"``, ``"passage"``, ...).
        num_envs, device, seed, continuous_actions, max_steps, scenario_kwargs: VmasEnv's.
        lambda_kwargs: :class:`VmasLambda`'s options (``cell_size``, ``connectivity``, ``floor``...).

    Raises:
        ValueError: an unknown scenario (the message lists VMAS's).
    """
    _vmas()
    from torchrl.envs import TransformedEnv
    from torchrl.envs.libs.vmas import VmasEnv

    known = sorted(VmasEnv.available_envs)
    if scenario not in known:
        raise ValueError(f"unknown VMAS scenario {scenario!r}; VMAS's scenarios are {known}")
    base = VmasEnv(scenario, num_envs=num_envs, device=device, seed=seed,
                   continuous_actions=continuous_actions, max_steps=max_steps, **scenario_kwargs)
    return TransformedEnv(base, VmasLambda(base, **(lambda_kwargs or {})))


def vmas_lambda_figure(env, path=None, *, env_index: int = 0, agent: int = 0,
                       transform: VmasLambda | None = None):
    """Two pictures of one environment of a VMAS task: VMAS's own render (``render(mode="rgb_array")``,
    with lambda drawn under it by VMAS's ``plot_position_function``) beside lambda over the wall map drawn
    from its own geometry (walls, their outline inflated by the agent radius, agents, the goal).

    Args:
        env: a ``TransformedEnv`` holding a :class:`VmasLambda` (e.g. :func:`make_vmas_env`), after reset.
        path: where to save the picture (png); ``None``: not saved.
        env_index: the environment drawn.
        agent: whose goal the field is drawn for (index in the group).
        transform: the :class:`VmasLambda` (default: the first in ``env``'s transforms).

    Returns:
        The matplotlib figure.
    """
    import matplotlib.pyplot as plt

    from ..domain.map_figures import lambda_image, plot_map_lambda

    if transform is None:
        found = getattr(env, "transform", None)
        found = ([found] if isinstance(found, VmasLambda)
                 else [t for t in found or () if isinstance(t, VmasLambda)])
        if not found:
            raise ValueError("vmas_lambda_figure needs an env with a VmasLambda transform, or transform=")
        transform = found[0]
    simulator = _simulator(env)
    field = transform.fields[int(transform.env_layout[env_index])]
    position, goal = transform.read_positions(None)
    position, goal = position[env_index].cpu().numpy(), goal[env_index, agent].cpu().numpy()
    wall_map = field.scenario
    x0, y0, x1, y1 = wall_map.bounds

    colours = lambda_image(field, goal)  # [ny, nx, 4]

    def lambda_rgba(points: np.ndarray) -> np.ndarray:
        """The picture's colour of the cell of each point ``[N, 2]``: RGBA ``[N, 4]``."""
        return colours[field.grid.cell_of(points)]

    image = _cropped(simulator.render(mode="rgb_array", env_index=env_index))
    with_lambda = _cropped(simulator.render(
        mode="rgb_array", env_index=env_index, plot_position_function=lambda_rgba,
        plot_position_function_range=((x0, x1), (y0, y1)),
        plot_position_function_precision=field.grid.resolution / 4))
    wide = (x1 - x0) > 2 * (y1 - y0)
    fig, axes = plt.subplots(3, 1, figsize=(12, 10)) if wide else plt.subplots(1, 3, figsize=(18, 6))
    axes[0].imshow(image)
    axes[0].set_title(f"VMAS's own render: {wall_map.name}, env {env_index}", fontsize=10)
    axes[1].imshow(with_lambda)
    axes[1].set_title(f"VMAS's render over lambda for agent {agent}'s goal", fontsize=10)
    for ax in axes[:2]:
        ax.set_axis_off()
    plot_map_lambda(field, goal, agents=position, ax=axes[2],
                    title=f"lambda on the wall map read from VMAS (cell {field.grid.resolution:g},\n"
                          f"agent radius {wall_map.agent_radius:g}; dashed: walls inflated by it)")
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=100, bbox_inches="tight")
    return fig


def _cropped(image: np.ndarray, margin: int = 12) -> np.ndarray:
    """``image`` ``[H, W, 3]`` cut down to its non-white part (VMAS frames its scene in a wide margin)."""
    rows, cols = np.nonzero((image < 250).any(-1))
    if rows.size == 0:
        return image
    r0, c0 = max(rows.min() - margin, 0), max(cols.min() - margin, 0)
    return image[r0:rows.max() + margin + 1, c0:cols.max() + margin + 1]


def write_vmas_lambda_figures(out, tasks: Sequence[str] = ("give_way", "passage"), *, cell_size=None,
                              seed: int = 0, scenario_kwargs: dict | None = None) -> list:
    """Write ``out/vmas_lambda_<task>.png`` (:func:`vmas_lambda_figure`, one environment after a reset)
    per VMAS task; returns the paths.

    ``scenario_kwargs`` (the scenarios' own options, e.g. ``{"n_passages": 4}`` for ``passage``) go to
    every task, and name the file: ``vmas_lambda_passage_n_passages4.png``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from pathlib import Path

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    scenario_kwargs = dict(scenario_kwargs or {})
    suffix = "".join(f"_{key}{value}" for key, value in sorted(scenario_kwargs.items()))
    written = []
    for task in tasks:
        env = make_vmas_env(task, num_envs=1, seed=seed, lambda_kwargs={"cell_size": cell_size},
                            **scenario_kwargs)
        env.reset()
        path = out / f"vmas_lambda_{task}{suffix}.png"
        fig = vmas_lambda_figure(env, path)
        plt.close(fig)
        written.append(path)
    return written


def _scenario_option(text: str) -> tuple[str, object]:
    """``KEY=VALUE`` of the command line, VALUE read as Python's literal where it is one (``4``, ``0.1``,
    ``True``), else kept as text."""
    import ast

    key, sep, value = text.partition("=")
    if not sep or not key:
        raise ValueError(f"a scenario option is KEY=VALUE (e.g. n_passages=4), got {text!r}")
    try:
        return key, ast.literal_eval(value)
    except (ValueError, SyntaxError):
        return key, value


if __name__ == "__main__":  # python -m torchrl_damac.integrations.vmas [TASK ...] --out docs/img
    import argparse

    parser = argparse.ArgumentParser(description="Pictures of lambda on VMAS tasks beside VMAS's render.")
    parser.add_argument("tasks", nargs="*", default=["give_way", "passage"])
    parser.add_argument("--out", default="docs/img")
    parser.add_argument("--cell-size", type=float, default=None)
    parser.add_argument("--scenario-option", action="append", default=[], metavar="KEY=VALUE",
                        help="a scenario's own option, e.g. n_passages=4 (repeatable)")
    args = parser.parse_args()
    options = dict(_scenario_option(text) for text in args.scenario_option)
    for written in write_vmas_lambda_figures(args.out, args.tasks, cell_size=args.cell_size,
                                             scenario_kwargs=options):
        print(written)
