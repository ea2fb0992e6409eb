"""Env throughput: env- and agent-steps/s of our navigation envs beside mpe2 and VMAS, one torch thread.

Measures, in one run and on one thread:

* ours (``make_env("crossing_corridor" | "bottleneck", num_envs=B)``), eager (``compile_step=False``)
  and compiled (``compile_step=True``), through three paths:

  - ``raw``: ``env._raw_step(x, y, vx, vy, gx, gy, action)`` (``NavigationWorld.step``), each
    call fed the previous call's state, so the loop follows a real trajectory;
  - ``env.step``: TorchRL's ``env.step(td)`` on one reused root tensordict (the env keeps the state);
  - ``step_and_maybe_reset``: TorchRL's rollout loop ``_, td = env.step_and_maybe_reset(td)``
    (step, ``step_mdp`` and the masked reset of finished envs);

  ``step_and_maybe_reset`` follows one trajectory from ``env.reset()`` over all its repeats, so it
  resets finished envs every ``max_steps`` steps (400 Crossing Corridor, 200 Bottleneck) as a
  collector would; the ``env.step`` loop is a detour from it, undone with ``env.set_state`` after
  each repeat (outside the timing);

* mpe2 ``simple_spread`` (v4, or v3 before mpe2 1.2) ``parallel_env`` with N=3 and N=6 (one Python env,
  so B=1 only);
* VMAS (optional: skipped with a message when ``import vmas`` fails) on a scenario of the Crossing
  Corridor's geometry written in :mod:`benchmarks._vmas_peer`, through its ``env.step(actions)``
  with MPE's five discrete actions; a B whose ``--repeats`` loops would exceed ``--peer-budget``
  seconds is timed over fewer steps (the table says how many), or skipped below 10 steps.

Every loop draws new random actions each step from a tensor (or list) made before the timed region.
A number is the median over ``--repeats`` timed loops of ``--steps`` steps, after a short warm-up;
the repeats of one env's three paths are interleaved (:func:`benchmarks.timing.interleaved`), and the
peers at each B are measured right after ours at that B, so that load changes on a shared machine hit
the compared numbers alike.
The compile time of the compiled step (its first call) is excluded and printed once per B.
``env-steps/s = B / (seconds per call)`` and ``agent-steps/s = env-steps/s * n_agents``.

Goals: >= 1M env-steps/s at N=6, B=4096 through ``step_and_maybe_reset``, and >= 100k
env-steps/s at B=8 for the raw step; the report ends with both. Results:
``benchmarks/results/env_throughput.md``; earlier anchors: ``/work/shared/design/reference-facts.md``.

Run (from the repository root): ``python -m benchmarks.env_throughput [--batch-sizes 1 8 64 512 4096]
[--steps 200] [--repeats 5] [--quick] [--out benchmarks/results/env_throughput.md]``.
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import shlex
import sys
import time
from dataclasses import dataclass, field

import torch

from torchrl_damac.envs import get_scenario, make_env
from torchrl_damac.envs.world import N_ACTIONS

from .timing import Loop, interleaved

ACTION = ("agents", "action")
PATHS = ("raw", "env.step", "step_and_maybe_reset")
SCENARIOS = ("crossing_corridor", "bottleneck")
VMAS_LAYOUT = "crossing_corridor"  # the geometry the VMAS peer is built on
MPE2_SIZES = (3, 6)
WARMUP_STEPS = 5
MIN_PEER_STEPS = 10  # below this a peer measurement is skipped rather than shortened


# ----------------------------------------------------------------------------- timing
@dataclass
class Row:
    """Seconds per call of each path at one batch size ``B`` (``None``: not measured)."""

    batch: int
    n_agents: int
    seconds: dict[str, float | None] = field(default_factory=dict)
    steps: int | None = None  # timed steps per repeat when a peer was shortened to fit its budget
    recompiles: int = 0  # graphs torch.compile built after the first call (warm-up and timed loops)

    def env_steps_per_s(self, path: str) -> float | None:
        s = self.seconds.get(path)
        return None if s is None else self.batch / s


def median_seconds_per_call(loops: dict[str, Loop], steps: int, repeats: int) -> dict[str, float]:
    """Per loop, the median over ``repeats`` of the wall time of ``run(steps)`` divided by ``steps``, the
    loops' repeats interleaved (:func:`benchmarks.timing.interleaved`; its clock synchronises CUDA, so
    queued kernels count)."""
    return {name: timed.median for name, timed in interleaved(loops, steps, repeats).items()}


# ----------------------------------------------------------------------------- ours
def bench_ours(scenario: str, batch: int, compiled: bool, steps: int, repeats: int, seed: int, device="cpu"):
    """Time the three paths of one env. Returns ``(Row, seconds of the first raw call)``.

    The raw loop carries its own state planes. ``step_and_maybe_reset`` follows one trajectory
    across its repeats, so its envs reset every ``max_steps`` steps as in a collector; the
    ``env.step`` loop (which never resets) is a detour from that trajectory, which is put back
    after each of its repeats with ``env.set_state`` (outside the timing).
    """
    if compiled:
        torch._dynamo.reset()  # one env per compile: no cache hits or recompile limit from earlier envs
    env = make_env(scenario, num_envs=batch, seed=seed, compile_step=compiled, device=device)
    n = env.n_agents
    generator = torch.Generator().manual_seed(seed)
    actions = torch.randint(N_ACTIONS, (max(steps, WARMUP_STEPS), batch, n),
                            generator=generator).to(device)  # [T, B, n]
    td = env.reset()
    x, y, vx, vy, gx, gy = env.state.unbind(0)  # planes [n, B]
    start = time.perf_counter()
    x, y, vx, vy, _, _ = env._raw_step(x, y, vx, vy, gx, gy, actions[0])
    first_call = time.perf_counter() - start

    def raw(count: int) -> None:
        nonlocal x, y, vx, vy
        for t in range(count):
            x, y, vx, vy, _, _ = env._raw_step(x, y, vx, vy, gx, gy, actions[t])

    step_td = td.clone()
    trajectory = {}

    def leave_trajectory() -> None:
        trajectory["state"] = (env.pos, env.vel, env.goal, env.steps)

    def rejoin_trajectory() -> None:
        env.set_state(*trajectory["state"])

    def step(count: int) -> None:
        for t in range(count):
            step_td.set(ACTION, actions[t])
            env.step(step_td)

    def step_and_maybe_reset(count: int) -> None:
        nonlocal td
        for t in range(count):
            td.set(ACTION, actions[t])
            _, td = env.step_and_maybe_reset(td)

    loops = {"raw": Loop(raw), "env.step": Loop(step, leave_trajectory, rejoin_trajectory),
             "step_and_maybe_reset": Loop(step_and_maybe_reset)}
    graphs_before = _compiled_graphs()
    median_seconds_per_call(loops, WARMUP_STEPS, 1)  # warm-up
    row = Row(batch, n, median_seconds_per_call(loops, steps, repeats))
    row.recompiles = _compiled_graphs() - graphs_before
    return row, first_call


def _compiled_graphs() -> int:
    """Graphs compiled by Dynamo in this process so far (a recompile in a timed loop would skew it)."""
    from torch._dynamo.utils import counters

    return counters["stats"]["unique_graphs"]


# ----------------------------------------------------------------------------- peers
def peer_steps(probe_seconds: float, steps: int, repeats: int, budget: float) -> int | None:
    """Timed steps per repeat that fit ``budget`` seconds (``steps`` if they do; ``None``: skip)."""
    if probe_seconds * steps * repeats <= budget:
        return steps
    fitted = int(budget / (probe_seconds * repeats))
    return fitted if fitted >= MIN_PEER_STEPS else None


def bench_vmas(batch: int, steps: int, repeats: int, budget: float, seed: int) -> Row:
    """VMAS ``env.step(actions)`` on the Crossing Corridor geometry (:mod:`benchmarks._vmas_peer`)."""
    import vmas

    from ._vmas_peer import MPE_ACTIONS_AS_VMAS, LayoutScenario

    layout = get_scenario(VMAS_LAYOUT)
    n = layout.n_agents
    env = vmas.make_env(scenario=LayoutScenario(), num_envs=batch, device="cpu", continuous_actions=False,
                        seed=seed, layout=layout)
    env.reset()
    generator = torch.Generator().manual_seed(seed)
    as_vmas = torch.tensor(MPE_ACTIONS_AS_VMAS)

    def draw(count: int) -> list[list[torch.Tensor]]:
        # per step, one [B] tensor per agent of MPE's five actions in VMAS's flat indices
        flat = as_vmas[torch.randint(N_ACTIONS, (count, n, batch), generator=generator)]
        return [list(per_step.unbind(0)) for per_step in flat]

    def loop_over(actions):
        def loop(count: int) -> None:
            for t in range(count):
                env.step(actions[t])
        return loop

    probe = loop_over(draw(WARMUP_STEPS))
    probe(1)  # first call (lazy buffers)
    per_call = median_seconds_per_call({"probe": Loop(probe)}, WARMUP_STEPS, 1)["probe"]
    row = Row(batch, n, {"env.step": None})
    fitted = peer_steps(per_call, steps, repeats, budget)
    if fitted is not None:
        row.steps = fitted if fitted != steps else None
        timed = {"env.step": Loop(loop_over(draw(fitted)))}
        row.seconds.update(median_seconds_per_call(timed, fitted, repeats))
    return row


def bench_mpe2(n_agents: int, steps: int, repeats: int, seed: int) -> Row:
    """mpe2 ``simple_spread`` ``parallel_env`` (one env): seconds per ``env.step(actions)``."""
    try:
        from mpe2 import simple_spread_v4 as simple_spread  # mpe2 >= 1.2
    except ImportError:
        from mpe2 import simple_spread_v3 as simple_spread  # mpe2 1.1

    env = simple_spread.parallel_env(N=n_agents, max_cycles=10**9, continuous_actions=False)
    env.reset(seed=seed)
    for k, agent in enumerate(env.agents):
        env.action_space(agent).seed(seed + k)
    actions = [{agent: env.action_space(agent).sample() for agent in env.agents}
               for _ in range(steps + WARMUP_STEPS)]

    def loop(count: int) -> None:
        for t in range(count):
            env.step(actions[t])

    loop(WARMUP_STEPS)
    return Row(1, n_agents, median_seconds_per_call({"env.step": Loop(loop)}, steps, repeats))


# ----------------------------------------------------------------------------- report
def si(value: float | None) -> str:
    if value is None:
        return "skipped"
    for scale, suffix in ((1e6, "M"), (1e3, "k")):
        if value >= scale:
            return f"{value / scale:.3g}{suffix}"
    return f"{value:.3g}"


def micros(seconds: float | None) -> str:
    if seconds is None:
        return "skipped"
    us = seconds * 1e6
    return f"{us:.0f}" if us >= 100 else f"{us:.3g}"


def ratio(a: float | None, b: float | None) -> str:
    if a is None or b is None:
        return "-"
    r = a / b
    return f"{r:.0f}x" if r >= 100 else f"{r:.3g}x"


def system_table(title: str, rows: list[Row], paths) -> list[str]:
    head = ["B"] + [f"{p} {what}" for p in paths for what in ("env-steps/s", "agent-steps/s", "us/step")]
    lines = [f"### {title}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in rows:
        cells = [str(row.batch) + (f" ({row.steps} steps)" if row.steps else "")]
        for p in paths:
            rate = row.env_steps_per_s(p)
            cells += [si(rate), si(None if rate is None else rate * row.n_agents), micros(row.seconds.get(p))]
        lines.append("| " + " | ".join(cells) + " |")
    return lines + [""]


def ours_columns():
    return [(mode, path) for mode in ("eager", "compiled") for path in PATHS]


def ratio_table(title: str, ours: dict, peer_rate, batches, scenario: str) -> list[str]:
    """``ours env-steps/s / peer env-steps/s`` per B; ``peer_rate(B)`` gives the peer's rate."""
    cols = ours_columns()
    head = ["B", "peer env-steps/s"] + [f"{mode} {path}" for mode, path in cols]
    lines = [f"### {title}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for B in batches:
        peer = peer_rate(B)
        cells = [str(B), si(peer)]
        for mode, path in cols:
            row = ours.get((scenario, mode, B))
            cells.append(ratio(None if row is None else row.env_steps_per_s(path), peer))
        lines.append("| " + " | ".join(cells) + " |")
    return lines + [""]


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def versions() -> str:
    import torchrl

    parts = [f"torch {torch.__version__}", f"torchrl {torchrl.__version__}"]
    for name in ("mpe2", "vmas"):
        try:
            module = __import__(name)
            parts.append(f"{name} {getattr(module, '__version__', '?')}")
        except ImportError:
            parts.append(f"{name} not installed")
    return ", ".join(parts)


# ----------------------------------------------------------------------------- main
def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--batch-sizes", type=int, nargs="+", default=[1, 8, 64, 512, 4096],
                        help="numbers of environments B stepped together")
    parser.add_argument("--steps", type=int, default=200, help="timed steps per repeat")
    parser.add_argument("--repeats", type=int, default=5,
                        help="timed loops per measurement; the median is reported")
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=SCENARIOS)
    parser.add_argument("--peer-budget", type=float, default=20.0,
                        help="seconds one peer measurement may take; longer ones are shortened, or skipped "
                             f"below {MIN_PEER_STEPS} steps")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--device", default="cpu",
                        help="where our envs run (the VMAS and mpe2 peers stay on the CPU)")
    parser.add_argument("--quick", action="store_true",
                        help="smoke test: B=8, 20 steps, 1 repeat (overrides those options)")
    parser.add_argument("--out", default=None, help="also write the markdown report to this file")
    args = parser.parse_args(argv)
    if args.quick:
        args.batch_sizes, args.steps, args.repeats = [8], 20, 1
    bad = [b for b in args.batch_sizes if b < 1]
    if bad:
        parser.error(f"--batch-sizes must be integers >= 1, got {bad}")
    for name in ("steps", "repeats"):
        if getattr(args, name) < 1:
            parser.error(f"--{name} must be >= 1, got {getattr(args, name)}")
    if not args.peer_budget > 0:
        parser.error(f"--peer-budget must be > 0 seconds, got {args.peer_budget}")
    return args


def main(argv=None) -> None:
    args = parse_args(argv)
    torch.set_num_threads(1)
    report: list[str] = []

    def emit(lines) -> None:
        lines = [lines] if isinstance(lines, str) else lines
        report.extend(lines)
        print("\n".join(lines), flush=True)

    began = time.perf_counter()
    emit([
        "## Env throughput (`python -m benchmarks.env_throughput`)",
        "",
        f"- command: `{shlex.join(['python', '-m', __spec__.name, *sys.argv[1:]])}`",
        f"- date: {datetime.datetime.now().isoformat(timespec='seconds')}",
        f"- {versions()}, Python {platform.python_version()}",
        f"- CPU: {cpu_model()}, {os.cpu_count()} logical cores; torch threads: {torch.get_num_threads()}",
        f"- load average at start: {', '.join(f'{v:.2f}' for v in os.getloadavg())}",
        f"- our envs on: {args.device}"
        + (f" ({torch.cuda.get_device_name(args.device)})" if args.device.startswith("cuda") else ""),
        f"- steps per repeat: {args.steps}, repeats: {args.repeats} (median), warm-up: {WARMUP_STEPS} steps, "
        f"seed {args.seed}",
        "",
    ])
    batches = args.batch_sizes

    def progress(what: str) -> None:
        print(f"[{time.perf_counter() - began:6.0f} s] {what}", file=sys.stderr, flush=True)

    # ---- measure: peers at each B right after ours at that B, so slow load drift hits both alike
    mpe2_rows: list[Row] = []
    try:
        import mpe2  # noqa: F401
    except ImportError as error:
        mpe2_missing = f"mpe2 skipped: {error}"
    else:
        mpe2_missing = None
        for n in MPE2_SIZES:
            progress(f"mpe2 simple_spread N={n}")
            mpe2_rows.append(bench_mpe2(n, args.steps, args.repeats, args.seed))
    try:
        import vmas  # noqa: F401
    except ImportError as error:
        vmas_missing = f"VMAS skipped (optional benchmark dependency): {error}"
    else:
        vmas_missing = None
    ours: dict[tuple[str, str, int], Row] = {}
    compile_seconds: dict[tuple[str, int], float] = {}
    vmas_rows: dict[int, Row] = {}
    for B in batches:
        for scenario in args.scenarios:
            for mode in ("eager", "compiled"):
                progress(f"ours {scenario} {mode} B={B}")
                row, first = bench_ours(scenario, B, mode == "compiled", args.steps, args.repeats, args.seed,
                                        args.device)
                ours[scenario, mode, B] = row
                if mode == "compiled":
                    compile_seconds[scenario, B] = first
        if vmas_missing is None:
            progress(f"VMAS B={B}")
            vmas_rows[B] = bench_vmas(B, args.steps, args.repeats, args.peer_budget, args.seed)

    # ---- report
    for scenario in args.scenarios:
        n = get_scenario(scenario).n_agents
        for mode in ("eager", "compiled"):
            rows = [ours[scenario, mode, B] for B in batches]
            emit(system_table(f"ours: {scenario} (N={n}), {mode}", rows, PATHS))
            if mode == "compiled":
                times = ", ".join(f"B={B}: {compile_seconds[scenario, B]:.2f} s" for B in batches)
                emit([f"compile time (first raw-step call, excluded above): {times}", ""])
                recompiled = [f"B={row.batch}: {row.recompiles}" for row in rows if row.recompiles]
                if recompiled:
                    emit([f"WARNING: torch.compile recompiled after the first call ({', '.join(recompiled)} "
                          "graphs); those rows include compile time", ""])
    mpe2_rate = {row.n_agents: row.env_steps_per_s("env.step") for row in mpe2_rows}
    for row in mpe2_rows:
        emit(system_table(f"mpe2: simple_spread parallel_env (N={row.n_agents}, one env)", [row],
                          ["env.step"]))
    if mpe2_missing:
        emit([mpe2_missing, ""])
    if vmas_rows:
        emit(system_table(f"VMAS: {VMAS_LAYOUT} geometry (N={get_scenario(VMAS_LAYOUT).n_agents}), "
                          f"discrete actions", list(vmas_rows.values()), ["env.step"]))
    if vmas_missing:
        emit([vmas_missing, ""])

    # ---- ratios against the peers measured above
    if vmas_rows and VMAS_LAYOUT in args.scenarios:
        emit(ratio_table(f"ratio: ours {VMAS_LAYOUT} / VMAS, same B (env-steps/s)", ours,
                         lambda B: vmas_rows[B].env_steps_per_s("env.step"), batches, VMAS_LAYOUT))
    for scenario in args.scenarios:
        n = get_scenario(scenario).n_agents
        if n in mpe2_rate:
            emit(ratio_table(f"ratio: ours {scenario} at B / mpe2 simple_spread N={n} (one env)", ours,
                             lambda B, n=n: mpe2_rate[n], batches, scenario))

    # ---- the goals
    goals = []
    big = ours.get((VMAS_LAYOUT, "compiled", 4096))
    if big is not None:
        rate = big.env_steps_per_s("step_and_maybe_reset")
        goals.append(f"- N=6, B=4096, compiled, step_and_maybe_reset: {si(rate)} env-steps/s "
                     f"(goal >= 1M: {'met' if rate >= 1e6 else 'NOT met'})")
    for scenario in args.scenarios:
        for mode in ("eager", "compiled"):
            row = ours.get((scenario, mode, 8))
            if row is not None:
                rate = row.env_steps_per_s("raw")
                goals.append(f"- {scenario}, B=8, {mode}, raw step: {si(rate)} env-steps/s "
                             f"(goal >= 100k: {'met' if rate >= 1e5 else 'NOT met'})")
    if goals:
        emit(["### goals", "", *goals, ""])
    emit([f"- load average at end: {', '.join(f'{v:.2f}' for v in os.getloadavg())}; "
          f"total time {time.perf_counter() - began:.0f} s"])

    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        with open(args.out, "w") as f:
            f.write("\n".join(report) + "\n")


if __name__ == "__main__":
    main()
