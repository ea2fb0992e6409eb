"""Cost of the A* utility lambda (paper Algorithm 2): per env step at B = 4096, and the one-off precompute.

Paper: "Domain-Aware Multiagent Reinforcement Learning in Navigation", section IV-B: lambda "can be
trivially precomputed with minimal cost". Goal of issue 3: the transform costs under 10 % of the env
step at B = 4096.

Per scenario, in the same run and interleaved (best of the repeats, :func:`benchmarks.timing.interleaved`):

* ``env step``: the collector's loop ``env.step_and_maybe_reset`` of a ``NavigationEnv`` (physics,
  sensors, reward, TorchRL bookkeeping), random actions;
* ``+ AStarLambda``: the same step through ``TransformedEnv(env, AStarLambda(scenario))``;
* ``lookup only``: ``AStarLambda._call`` on a step's output (the two cell indices and one gather);
* ``precompute``: building ``AStarLambda(scenario)`` (rasterise, all-pairs Dijkstra, route checks,
  normalisation), at the default resolution and finer ones.

Run: ``python -m benchmarks.ad_hoc.lambda_cost [--num-envs 4096] [--repeats 9] [--steps 20] [--threads 1]``.
"""
from __future__ import annotations

import argparse
import functools
import platform

import torch
from torchrl.envs import TransformedEnv

from torchrl_damac import get_scenario, make_env
from torchrl_damac.domain import AStarLambda
from torchrl_damac.domain.fields import clear_field_cache

from ..timing import Loop, interleaved

SCENARIOS = ("bottleneck", "crossing_corridor")


def run_steps(env, state, actions, steps: int) -> None:
    """The loop a collector runs: ``env.step_and_maybe_reset`` on the previous root."""
    for k in range(steps):
        state[0].set(("agents", "action"), actions[k % len(actions)])
        _, state[0] = env.step_and_maybe_reset(state[0])


def run_calls(transform, next_td, steps: int) -> None:
    for _ in range(steps):
        transform._call(next_td)


def time_build(scenario, resolution, repeats: int) -> tuple[float, int]:
    built = []

    def build(count: int) -> None:
        built.append(AStarLambda(scenario, resolution=resolution))

    # clear_field_cache: time the computation, not LambdaField's cache of it
    timed = interleaved({"build": Loop(build, before=clear_field_cache)}, 1, repeats)["build"]
    return timed.best, built[-1].field.grid.n_free


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=4096)
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    B = args.num_envs
    print(f"# lambda cost: B = {B}, {args.threads} thread(s), device {args.device}, "
          f"torch {torch.__version__}, {platform.processor() or platform.machine()}; "
          f"best of {args.repeats} x {args.steps} steps (shared machine: "
          f"the best repeat is the least disturbed)\n")
    print("| scenario | env step (ms) | + AStarLambda (ms) | share of step | lookup only (ms) "
          "| lookup share |")
    print("|---|---:|---:|---:|---:|---:|")
    for name in SCENARIOS:
        base = make_env(name, num_envs=B, device=args.device, seed=0)
        lam = TransformedEnv(make_env(name, num_envs=B, device=args.device, seed=0), AStarLambda(name))
        g = torch.Generator().manual_seed(0)
        actions = torch.randint(0, 5, (16, B, base.scenario.n_agents), generator=g).to(args.device)
        td_base, td_lam = [base.reset()], [lam.reset()]
        run_steps(base, td_base, actions, 3)  # warm-up
        run_steps(lam, td_lam, actions, 3)
        next_td = td_lam[0].exclude(("agents", "lambda"))
        timed = interleaved({"plain": Loop(functools.partial(run_steps, base, td_base, actions)),
                             "shaped": Loop(functools.partial(run_steps, lam, td_lam, actions)),
                             "lookup": Loop(functools.partial(run_calls, lam.transform, next_td))},
                            args.steps, args.repeats)
        p, s, c = (timed[k].best * 1e3 for k in ("plain", "shaped", "lookup"))
        print(f"| {name} | {p:.2f} | {s:.2f} | {(s - p) / p:+.1%} | {c:.3f} | {c / p:.1%} |")

    print("\n| scenario | resolution | grid | free cells | table entries | precompute (ms) |")
    print("|---|---:|---:|---:|---:|---:|")
    for name in SCENARIOS:
        scenario = get_scenario(name)
        for resolution in (None, 0.125, 0.05):
            seconds, n_free = time_build(scenario, resolution, repeats=3 if resolution == 0.05 else 5)
            grid = AStarLambda(scenario, resolution=resolution).field.grid
            h = scenario.cell_size if resolution is None else resolution
            label = f"{h:g}" + (" (default)" if resolution is None else "")
            print(f"| {name} | {label} | {grid.shape[0]} x {grid.shape[1]} | {n_free} | {n_free ** 2:.2e} | "
                  f"{seconds * 1e3:.1f} |")


if __name__ == "__main__":
    main()
