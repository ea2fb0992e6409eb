"""DAMAC update throughput: updates/s at batch 1024 against a matmul ceiling measured in the same run.

Paper: "Domain-Aware Multiagent Reinforcement Learning in Navigation", section V-A (batch 1024,
2 x 128 leaky-ReLU networks, Adam lr 1e-3, tau 1e-3). Anchor: the MAAC reference code runs about
11 updates/s with 3 agents and 4.5 with 6 agents at batch 1024 on one thread of this machine.

One update = ``DAMACLoss`` forward (target policy + target critic on o', critic on (o, u), current
policy + critic on (o, u ~ pi)), backward of ``loss_actor + loss_qvalue``, one Adam step each for the
actor and the critic, and one ``SoftUpdate`` of both targets.

The FLOP count of one update uses ``torch.utils.flop_counter``'s per-op formulas (matmuls of the
forward and backward passes, counted at dispatch). The ceiling is the sustained rate of a
``[1024, 128] x [128, 128]`` GEMM loop at the same thread count; ``floor ms = FLOPs / ceiling`` and
``of ceiling = floor / measured``.

Every rate is timed by :func:`benchmarks.timing.measure` (``torch.utils.benchmark.Timer.blocked_autorange``
over ``--seconds``, after 3 untimed calls): the median over its timed blocks; the report ends with the largest
IQR / median of its rows.

Memory traffic: the same pass records the bytes each op reads and writes (views excluded; see
:class:`OpCost`). Against the copy bandwidth of a buffer that stays in cache and of one that does
not, measured in the same process, that gives a traffic floor and a roofline floor (per op, the
slower of FLOPs / ceiling and bytes / bandwidth, summed). On this machine most of the gap between
the FLOP floor and the measured time is elementwise work moving 3 MB activations.

Each (threads, runtime) configuration runs in a fresh process. ``runtime=tuned`` applies
:func:`torchrl_damac.runtime.tune_cpu_runtime` (flush denormals, keep freed memory) as the Trainer does;
``runtime=default`` is torch's defaults, the peer in the same run. ``page faults/s`` are the process's
minor page faults while timing.

Run (from the repository root): ``python -m benchmarks.update_throughput [--seconds 3] [--threads 1 2]
[--runtime tuned default]``.

**Per algorithm** (``--algorithms``): one row per method of :mod:`torchrl_damac.algorithms` and map
(3 and 6 agents), one thread, tuned runtime, batch 1024, each method's own update through the
``Algorithm`` interface: DAMAC, MAAC and MADDPG one off-policy update (critic step, policy step with
the updated critic, ``SoftUpdate``) on one replay sample; COMA one critic step and one policy step on
1024 transitions of collected episodes (TD(lambda) targets computed once per batch, not timed);
MAPPO one clipped-PPO minibatch step (actor and critic, one Adam) on 1024 transitions (GAE computed
once per batch, not timed). With ``--maac-dir DIR`` (a checkout of shariqiqbal2810/MAAC outside this
repository) the same run also times MAAC's reference code through :mod:`benchmarks.maac_reference_harness`
in a child process (its ``update_critic`` + ``update_policies`` + ``update_all_targets``, sampling
excluded, one thread), and the MAAC rows print our speed-up over it.
"""
from __future__ import annotations

import argparse
import functools
import json
import os
import platform
import resource
import time

import torch
from tensordict import TensorDict
from torch.utils._python_dispatch import TorchDispatchMode
from torch.utils._pytree import tree_flatten
from torch.utils.flop_counter import flop_registry
from torchrl.objectives import SoftUpdate

from torchrl_damac.modules import make_actor, make_critic
from torchrl_damac.objectives import DAMACLoss
from torchrl_damac.runtime import tune_cpu_runtime

from . import run_module
from . import timing

# (scenario, n_agents, obs_dim) of the paper's two maps, as make_env builds them
SIZES = (("bottleneck", 3, 18), ("crossing_corridor", 6, 24))
RUNTIMES = ("tuned", "default")
MAAC_REFERENCE = {3: 11.0, 6: 4.5}  # updates/s of the MAAC reference code, one thread, batch 1024
N_ACTIONS = 5
CACHE_MB, DRAM_MB = 8, 512  # copy sizes for the in-cache and out-of-cache stream bandwidth


def make_batch(batch_size: int, n_agents: int, obs_dim: int, seed: int = 0) -> TensorDict:
    """A flat batch of transitions with the env's keys and shapes (random contents)."""
    g = torch.Generator().manual_seed(seed)
    B, n = batch_size, n_agents

    def agents(**extra):
        return TensorDict({"observation": torch.randn(B, n, obs_dim, generator=g),
                           "lambda": torch.rand(B, n, 1, generator=g), **extra}, [B, n])

    return TensorDict({
        "agents": agents(action=torch.randint(N_ACTIONS, (B, n), generator=g)),
        "next": TensorDict({
            "agents": agents(reward=torch.randn(B, n, 1, generator=g)),
            "done": torch.zeros(B, 1, dtype=torch.bool),
            "terminated": torch.zeros(B, 1, dtype=torch.bool),
        }, [B]),
    }, [B])


def build(n_agents: int, obs_dim: int):
    loss = DAMACLoss(make_actor(n_agents, obs_dim), make_critic(n_agents, obs_dim), beta=1.0)
    loss.make_value_estimator(gamma=0.99)
    updater = SoftUpdate(loss, tau=1e-3)
    # fused Adam: one kernel per step instead of a few per parameter (about half the optimiser time here)
    actor_optim = torch.optim.Adam(loss.actor_network_params.values(True, True), lr=1e-3, fused=True)
    critic_optim = torch.optim.Adam(loss.qvalue_network_params.values(True, True), lr=1e-3, fused=True)

    def update(batch: TensorDict) -> None:
        out = loss(batch)
        (out["loss_actor"] + out["loss_qvalue"]).backward()
        actor_optim.step()
        critic_optim.step()
        actor_optim.zero_grad(set_to_none=True)
        critic_optim.zero_grad(set_to_none=True)
        updater.step()

    return update


def matmul_ceiling(seconds: float) -> float:
    """FLOP/s of a ``[1024, 128] x [128, 128]`` GEMM loop (2*M*N*K FLOPs per product)."""
    a, b = torch.randn(1024, 128), torch.randn(128, 128)
    out = torch.empty(1024, 128)
    reps = 50

    def gemms():
        for _ in range(reps):
            torch.mm(a, b, out=out)

    return timing.per_second(gemms, seconds) * reps * 2 * 1024 * 128 * 128


def _tensors(tree) -> list[torch.Tensor]:
    return [x for x in tree_flatten(tree)[0] if isinstance(x, torch.Tensor)]


def _nbytes(t: torch.Tensor) -> int:
    """Bytes an op reads or writes through ``t``: its elements, or its storage if that is smaller
    (an expanded tensor reads its storage once)."""
    return min(t.numel() * t.element_size(), t.untyped_storage().nbytes())


class OpCost(TorchDispatchMode):
    """Per dispatched op: FLOPs (``torch.utils.flop_counter``'s formulas, matmul-like ops only) and
    bytes moved, a lower bound on its memory traffic if no operand stays in cache between ops.

    Bytes: every distinct input storage read once, every output written once, every argument the
    op mutates in place (``add_``, Adam's state) read and written. Views (``transpose``, ``detach``,
    ``view``) move nothing. (``FlopCounterMode`` itself cannot be used here: its module tracker
    evaluates ``TensorDictParams`` as booleans.)
    """

    def __init__(self):
        super().__init__()
        self.ops: list[tuple[int, int]] = []  # (flops, bytes) per op, in dispatch order

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        out = func(*args, **kwargs)
        formula = flop_registry.get(func._overloadpacket)
        flops = formula(*args, **kwargs, out_val=out) if formula is not None else 0
        moved = 0
        if not func.is_view:
            reads = {t.untyped_storage().data_ptr(): _nbytes(t) for t in _tensors((args, kwargs))}
            moved = sum(reads.values())
            schema_args = func._schema.arguments
            bound = dict(zip((a.name for a in schema_args), args)) | kwargs
            mutated = [bound.get(a.name) for a in schema_args
                       if a.alias_info is not None and a.alias_info.is_write]
            written = {t.untyped_storage().data_ptr(): _nbytes(t) for t in _tensors([mutated, out])}
            moved += sum(written.values())
        self.ops.append((flops, moved))
        return out

    def floors(self, ceiling: float, bandwidth: float) -> dict:
        """Lower bounds on the update's time (s): ``flop`` = FLOPs / ceiling, ``traffic`` = bytes /
        bandwidth, ``roofline`` = sum over ops of the larger of the two (each op waits for its slower
        resource)."""
        return {
            "flop": sum(f for f, _ in self.ops) / ceiling,
            "traffic": sum(b for _, b in self.ops) / bandwidth,
            "roofline": sum(max(f / ceiling, b / bandwidth) for f, b in self.ops),
        }


def update_cost(update, batch) -> OpCost:
    counter = OpCost()
    with counter:
        update(batch)
    return counter


def stream_bandwidth(megabytes: int, seconds: float) -> float:
    """Bytes/s of ``y.copy_(x)`` over ``megabytes`` (read + write counted): a buffer that stays in
    cache (a few MB, like one activation) or one that does not (hundreds of MB)."""
    x = torch.randn(megabytes * 2**20 // 4)
    y = torch.empty_like(x)
    return timing.per_second(lambda: y.copy_(x), seconds) * 2 * x.numel() * x.element_size()


def measure(threads: int, runtime: str, seconds: float, batch_size: int) -> list[dict]:
    """One row per scenario, measured in this process with ``runtime`` settings."""
    torch.set_num_threads(threads)
    if runtime == "tuned":
        tune_cpu_runtime()
    torch.manual_seed(0)
    ceiling = matmul_ceiling(seconds)
    bandwidth = {"cache": stream_bandwidth(CACHE_MB, seconds / 2),
                 "dram": stream_bandwidth(DRAM_MB, seconds / 2)}
    rows = []
    for scenario, n, obs_dim in SIZES:
        update = build(n, obs_dim)
        batch = make_batch(batch_size, n, obs_dim)
        update(batch)  # counted in steady state: the first step also creates Adam's state
        cost = update_cost(update, batch)
        faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        start = time.perf_counter()
        timed = timing.measure(functools.partial(update, batch), seconds)
        faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults
        faults_per_s = faults / (time.perf_counter() - start)
        rows.append({
            "scenario": scenario, "agents": n, "threads": threads, "runtime": runtime,
            "ups": timed.per_second, "spread": timed.spread,
            "faults_per_s": faults_per_s, "ceiling": ceiling, "bandwidth": bandwidth,
            "flops": sum(f for f, _ in cost.ops), "bytes": sum(b for _, b in cost.ops),
            "floors": {where: cost.floors(ceiling, bw) for where, bw in bandwidth.items()},
        })
    return rows


#: rows beside the algorithms' own: (algorithm, config overrides)
VARIANTS = {"damac (bf16)": ("damac", {"precision": "bf16"})}


def algorithm_update(name: str, n_agents: int, obs_dim: int, batch_size: int, device="cpu", **config):
    """A zero-argument function running one update of algorithm ``name`` (see the module docstring)."""
    from torchrl_damac.algorithms import ALGORITHMS, build_algorithm

    cls = ALGORITHMS[name]
    algo = build_algorithm(cls.config_class(beta=1.0, **config), n_agents, obs_dim, N_ACTIONS, device)
    if not algo.on_policy:
        batch = make_batch(batch_size, n_agents, obs_dim).to(device)
        if algo.reward_shaping is not None:
            algo.shape_rewards(batch)
        return lambda: algo.update(batch)
    episodes = 8  # collected episodes [8, batch / 8], flattened: the on-policy minibatch of 1024
    data = make_batch(batch_size, n_agents, obs_dim).reshape(episodes, batch_size // episodes).to(device)
    with torch.no_grad():
        data.update(algo.actor(data.select(("agents", "observation"))))  # logits, log-probs of the actions
        data.set(("agents", "action"), make_batch(batch_size, n_agents, obs_dim, seed=1)["agents", "action"]
                 .reshape(episodes, -1, n_agents).to(device))
    loss = algo.loss
    if name == "coma":
        loss.compute_value_target(data)
        flat = data.reshape(-1)

        def coma_step():
            q_loss, _ = loss.qvalue_loss(flat)
            algo._step("critic", q_loss, loss.qvalue_network_params.values(True, True),
                       algo.critic_max_grad_norm)
            a_loss, _ = loss.actor_loss(flat)
            algo._step("actor", a_loss, loss.actor_network_params.values(True, True), algo.cfg.max_grad_norm)
        return coma_step
    with torch.no_grad():
        loss.value_estimator(data, params=loss.critic_network_params,
                             target_params=loss.target_critic_network_params)
    flat, params = data.reshape(-1), list(loss.parameters())

    def ppo_step():
        out = loss(flat)
        algo._step("actor_critic", out["loss_objective"] + out["loss_critic"] + out["loss_entropy"], params,
                   algo.cfg.max_grad_norm)
    return ppo_step


def measure_algorithms(seconds: float, batch_size: int, device="cpu") -> list[dict]:
    """One row per (algorithm, map), one thread, tuned runtime, in this process."""
    from torchrl_damac.algorithms import ALGORITHMS

    torch.set_num_threads(1)
    tune_cpu_runtime()
    rows = []
    variants = {name: (name, {}) for name in ALGORITHMS} | VARIANTS
    for name, (algorithm, config) in variants.items():
        for scenario, n, obs_dim in SIZES:
            torch.manual_seed(0)
            update = algorithm_update(algorithm, n, obs_dim, batch_size, device, **config)
            update()  # steady state: the first step also creates Adam's state
            timed = timing.measure(update, seconds)
            rows.append({"algorithm": name, "scenario": scenario, "agents": n, "flops": update_flops(update),
                         "ups": timed.per_second, "spread": timed.spread})
    ceiling = matmul_ceiling(seconds) if device == "cpu" else None
    return [dict(r, ceiling=ceiling) for r in rows]


def update_flops(update) -> int:
    """FLOPs of one call of ``update`` (``torch.utils.flop_counter``'s formulas, forward and backward)."""
    counter = OpCost()
    with counter:
        update()
    return sum(flops for flops, _ in counter.ops)


def maac_reference_at(maac_dir: str, n: int, obs_dim: int, seconds: float, batch_size: int,
                      gemms: bool = False) -> dict:
    """``{"ups", "flops"}`` of MAAC's reference update with ``n`` agents, in a fresh child process; with
    ``gemms`` also ``"layer_gemm_ups"`` and ``"layer_flops"``, its layer GEMMs replayed alone
    (:mod:`benchmarks.ad_hoc.gemm_replay`)."""
    args = ["--maac-dir", os.path.abspath(maac_dir), "--agents", n, "--obs-dim", obs_dim,
            "--batch-size", batch_size, "--seconds", seconds] + (["--gemms"] if gemms else [])
    result = json.loads(run_module(f"{__package__}.maac_reference_harness", *args).strip().splitlines()[-1])
    return {"ups": result["updates_per_s"], "flops": result["flops_per_update"],
            "layer_gemm_ups": result.get("layer_gemms_per_s"),
            "layer_flops": result.get("layer_flops_per_update")}


def maac_reference(maac_dir: str, seconds: float, batch_size: int) -> dict:
    """:func:`maac_reference_at` per agent count of ``SIZES``."""
    return {n: maac_reference_at(maac_dir, n, obs_dim, seconds, batch_size) for _, n, obs_dim in SIZES}


def main_algorithms(args) -> None:
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    where = torch.cuda.get_device_name(args.device) if args.device.startswith("cuda") else "cpu"
    print(f"torch {torch.__version__}, {os.cpu_count()} cores, batch {args.batch_size}, 1 thread, "
          f"device {args.device} ({where}), load average before: {load}\n")
    out = run_module(__spec__.name, "--child-algorithms", "--seconds", args.seconds,
                     "--batch-size", args.batch_size, "--device", args.device)
    rows = json.loads(out.strip().splitlines()[-1])
    reference = maac_reference(args.maac_dir, args.seconds, args.batch_size) if args.maac_dir else {}
    print(f"load average after: {', '.join(f'{x:.2f}' for x in os.getloadavg())}\n")
    ceiling = rows[0]["ceiling"]
    if ceiling:
        print("GEMM ceiling ([1024, 128] x [128, 128] loop, 1 thread, same child process): "
              f"{ceiling / 1e9:.1f} GFLOP/s\n")
    print("| algorithm | scenario | agents | updates/s | ms/update | MFLOP/update | GFLOP/s "
          "| of GEMM ceiling | MAAC reference updates/s (same run) | reference MFLOP/update "
          "| reference GFLOP/s | ours / reference "
          "| ours / reference at most (ours at the ceiling) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        ref = reference.get(r["agents"]) if r["algorithm"] == "maac" else None
        flop_rate = r["flops"] * r["ups"]  # FLOP/s
        share = f"{flop_rate / ceiling:.0%}" if ceiling else ""
        cells = [r["algorithm"], r["scenario"], r["agents"], f"{r['ups']:.1f}", f"{1e3 / r['ups']:.1f}",
                 f"{r['flops'] / 1e6:.0f}", f"{flop_rate / 1e9:.1f}", share]
        if ref:
            bound = f"{ceiling / r['flops'] / ref['ups']:.1f}x" if ceiling else ""
            cells += [f"{ref['ups']:.1f}", f"{ref['flops'] / 1e6:.0f}",
                      f"{ref['flops'] * ref['ups'] / 1e9:.1f}", f"{r['ups'] / ref['ups']:.1f}x", bound]
        else:
            cells += [""] * 5
        print("| " + " | ".join(map(str, cells)) + " |")
    print(f"\n{_spread_note(rows)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="timing window per measurement")
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--batch-size", type=int, default=1024)
    parser.add_argument("--runtime", nargs="+", choices=RUNTIMES, default=list(RUNTIMES),
                        help="tuned: torchrl_damac.runtime.tune_cpu_runtime() as the Trainer applies it; "
                             "default: torch's defaults (the peer)")
    parser.add_argument("--algorithms", action="store_true",
                        help="one row per algorithm (3 and 6 agents, 1 thread) instead of the DAMAC roofline "
                             "tables")
    parser.add_argument("--maac-dir", default=None,
                        help="with --algorithms: a checkout of shariqiqbal2810/MAAC (outside this "
                             "repository) to time in the same run")
    parser.add_argument("--device", default="cpu",
                        help="with --algorithms: where the networks and the batch live")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--child-algorithms", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child_algorithms:
        print(json.dumps(measure_algorithms(args.seconds, args.batch_size, args.device)))
        return
    if args.algorithms:
        main_algorithms(args)
        return
    if args.child:  # one configuration in a fresh process: print its rows as JSON
        print(json.dumps(measure(args.threads[0], args.runtime[0], args.seconds, args.batch_size)))
        return

    cpu = platform.processor() or platform.machine()
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"torch {torch.__version__}, {cpu}, {os.cpu_count()} cores, batch {args.batch_size}, "
          f"load average before: {load}\n")
    rows = []
    for threads in args.threads:
        for runtime in args.runtime:
            # a fresh process per configuration: malloc settings cannot be undone within one
            out = run_module(__spec__.name, "--child", "--threads", threads, "--runtime", runtime,
                             "--seconds", args.seconds, "--batch-size", args.batch_size)
            rows += json.loads(out.strip().splitlines()[-1])
    print(f"load average after: {', '.join(f'{x:.2f}' for x in os.getloadavg())}\n")
    print("| scenario | agents | threads | runtime | updates/s | ms/update | page faults/s | MFLOP/update "
          "| GEMM ceiling GFLOP/s | floor ms | of ceiling | vs MAAC ref (1 thread) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        floor_ms = 1e3 * r["flops"] / r["ceiling"]
        print(f"| {r['scenario']} | {r['agents']} | {r['threads']} | {r['runtime']} | {r['ups']:.1f} "
              f"| {1e3 / r['ups']:.2f} | {r['faults_per_s']:.0f} | {r['flops'] / 1e6:.0f} "
              f"| {r['ceiling'] / 1e9:.1f} | {floor_ms:.2f} | {floor_ms * r['ups'] / 1e3:.0%} "
              f"| {r['ups'] / MAAC_REFERENCE[r['agents']]:.1f}x |")

    print(f"\nMemory traffic (bytes each op reads and writes, views excluded) against the copy bandwidth of "
          f"a {CACHE_MB} MB buffer (in cache) and a {DRAM_MB} MB one (from DRAM), same process. "
          "Roofline = sum over "
          "ops of max(FLOPs / ceiling, bytes / bandwidth), a lower bound on the update's time for this "
          "sequence of ops.\n")
    print("| scenario | agents | threads | runtime | MB moved/update | copy GB/s cache / DRAM "
          "| FLOP floor ms | traffic floor ms cache / DRAM | roofline ms cache / DRAM | measured ms "
          "| measured / roofline DRAM |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        fl = {where: {k: 1e3 * v for k, v in f.items()} for where, f in r["floors"].items()}
        ms = 1e3 / r["ups"]
        print(f"| {r['scenario']} | {r['agents']} | {r['threads']} | {r['runtime']} | {r['bytes'] / 1e6:.0f} "
              f"| {r['bandwidth']['cache'] / 1e9:.1f} / {r['bandwidth']['dram'] / 1e9:.1f} "
              f"| {fl['dram']['flop']:.1f} | {fl['cache']['traffic']:.1f} / {fl['dram']['traffic']:.1f} "
              f"| {fl['cache']['roofline']:.1f} / {fl['dram']['roofline']:.1f} | {ms:.1f} "
              f"| {ms / fl['dram']['roofline']:.2f} |")
    print(f"\n{_spread_note(rows)}")


def _spread_note(rows: list[dict]) -> str:
    return (f"updates/s: the median over torch.utils.benchmark's timed blocks (benchmarks.timing); "
            f"largest IQR / median of these rows: {max(r['spread'] for r in rows):.1%}")


if __name__ == "__main__":
    main()
