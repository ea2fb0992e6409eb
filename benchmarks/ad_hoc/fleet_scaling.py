"""How cost grows with the fleet: env steps/s and updates/s for 3, 6, 12 and 24 agents on one open map.

    python -m benchmarks.ad_hoc.fleet_scaling [--agents 3 6 12 24] [--seconds 3] [--batches 64 1024]

The map is ``open_room`` with ``n_agents`` agents (independent spawns: the room is too small for 24
separated discs, which does not matter for timing). Env rows time ``step_and_maybe_reset`` with the
lambda transform, random actions, one thread. Update rows time one update of DAMAC (the counterfactual
critic reads all n observations and the others' actions, and there are n critics, so its cost should
grow about as n^2) and of MAAC (attention over the others: per-agent encoders plus an n x n attention,
n^2 only in the small attention products), at batch 1024, one thread, through the ``Algorithm``
interface as ``benchmarks.update_throughput --algorithms`` does (every rate the median of
:func:`benchmarks.timing.per_second` over ``--seconds``). The exponent ``p`` is the least-squares slope
of log(time) against log(n). The last column converts an update's time into the update cost of 10k
episodes of 200 steps at the paper's schedule (4 updates per 100 env steps counted over the 8
rollouts: 80k updates). With ``--maac-dir DIR`` (a checkout of shariqiqbal2810/MAAC outside this
repository, as for ``benchmarks.update_throughput``) each fleet size also times MAAC's reference update in a
child process of the same run, beside our MAAC.
"""
from __future__ import annotations

import argparse
import os

import numpy as np
import torch

from torchrl_damac.envs import make_env
from torchrl_damac.runtime import tune_cpu_runtime

from ..timing import per_second
from ..update_throughput import algorithm_update, maac_reference_at

PAPER_UPDATES_10K = 10_000 * 200 // 100 * 4  # 10k episodes x 200 steps, 4 updates per 100 env steps


def env_steps_per_s(n_agents: int, batch: int, seconds: float) -> tuple[float, int]:
    env = make_env("open_room", num_envs=batch, n_agents=n_agents, seed=0, domain_knowledge=True,
                   separate_spawns=False, max_steps=200)
    td = env.reset()
    obs_dim = td.get(("agents", "observation")).shape[-1]
    actions = torch.randint(5, (64, batch, n_agents), generator=torch.Generator().manual_seed(0))
    state = {"t": 0, "td": td}

    def step():
        state["td"].set(("agents", "action"), actions[state["t"] % 64])
        _, state["td"] = env.step_and_maybe_reset(state["td"])
        state["t"] += 1

    return per_second(step, seconds) * batch, obs_dim


def exponent(ns, values) -> float:
    return float(np.polyfit(np.log(ns), np.log(values), 1)[0])


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", type=int, nargs="+", default=[3, 6, 12, 24])
    parser.add_argument("--batches", type=int, nargs="+", default=[64, 1024],
                        help="parallel envs for the env rows")
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--algorithms", nargs="+", default=["damac", "maac"])
    parser.add_argument("--maac-dir", default=None,
                        help="a checkout of MAAC's reference code to time beside ours")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    tune_cpu_runtime()
    print(f"torch {torch.__version__}, {os.cpu_count()} cores, 1 thread, load average "
          f"{', '.join(f'{x:.2f}' for x in os.getloadavg())}\n")
    env_rates = {B: [] for B in args.batches}
    obs_dims = []
    for n in args.agents:
        for B in args.batches:
            steps, obs_dim = env_steps_per_s(n, B, args.seconds)
            env_rates[B].append(steps)
        obs_dims.append(obs_dim)
    ups = {name: [] for name in args.algorithms}
    for name in args.algorithms:
        for n, obs_dim in zip(args.agents, obs_dims):
            torch.manual_seed(0)
            update = algorithm_update(name, n, obs_dim, 1024)
            update()
            ups[name].append(per_second(update, args.seconds))
    reference = [maac_reference_at(args.maac_dir, n, d, args.seconds, 1024)["ups"]
                 for n, d in zip(args.agents, obs_dims)] if args.maac_dir else []
    compare = bool(reference) and "maac" in ups
    header = " | ".join([f"env steps/s (B={B})" for B in args.batches]
                        + [f"{a} updates/s" for a in args.algorithms]
                        + [f"{a}: hours of updates per 10k episodes" for a in args.algorithms]
                        + (["MAAC reference updates/s", "maac / reference"] if compare else []))
    print(f"| agents | obs dim | {header} |")
    print("|---|---|" + "---|" * (len(args.batches) + 2 * len(args.algorithms) + 2 * compare))
    for k, n in enumerate(args.agents):
        cells = ([f"{env_rates[B][k]:,.0f}" for B in args.batches]
                 + [f"{ups[a][k]:.1f}" for a in args.algorithms])
        cells += [f"{PAPER_UPDATES_10K / ups[a][k] / 3600:.1f}" for a in args.algorithms]
        if compare:
            cells += [f"{reference[k]:.2f}", f"{ups['maac'][k] / reference[k]:.1f}x"]
        print(f"| {n} | {obs_dims[k]} | " + " | ".join(cells) + " |")
    print()
    for B in args.batches:
        print(f"env: time per env step grows as n^{exponent(args.agents, [1 / r for r in env_rates[B]]):.2f} "
              f"(B={B})")
    for a in args.algorithms:
        print(f"{a}: time per update grows as n^{exponent(args.agents, [1 / r for r in ups[a]]):.2f}")


if __name__ == "__main__":
    main()
