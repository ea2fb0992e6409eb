#!/usr/bin/env python
"""Update-throughput harness for MAAC's public reference code.

Reference: github.com/shariqiqbal2810/MAAC (Iqbal & Sha, ICML 2019),
commit 6174a01251251e6778c4ada26bc8d9cd930e3856, checked out unmodified OUTSIDE this repository
(``git clone https://github.com/shariqiqbal2810/MAAC /tmp/MAAC``) and named by $MAAC_DIR or
``--maac-dir``; it is never committed here. ``python -m benchmarks.update_throughput --algorithms
--maac-dir DIR`` runs this harness in a child process (``python -m benchmarks.maac_reference_harness``
from the repository root), in the same run as our own rows. It imports torch, numpy and the
``benchmarks`` package's torch-only modules (``timing``, ``ad_hoc.gemm_replay``), never ``torchrl_damac``.

Timing: :func:`benchmarks.timing.measure` (``torch.utils.benchmark``'s blocked autorange over
``--seconds`` after ``--warmup`` seconds of discarded blocks): the median updates/s over the timed
blocks, with its IQR / median beside it in the JSON.

One timed update is exactly what MAAC's main.py does per gradient step:

    model.update_critic(sample, logger=logger)
    model.update_policies(sample, logger=logger)
    model.update_all_targets()

with the model built as main.py builds it (AttentionSAC.init_from_env with
main.py's defaults: tau=1e-3, pi_lr=q_lr=1e-3, gamma=0.99, pol/critic hidden
128, 4 attention heads, reward_scale=100), discrete actions (5 per agent), and
``model.prep_training(device='cpu')`` called beforehand (train mode).

``sample`` comes from MAAC's own ReplayBuffer (filled with random transitions:
N(0,1) obs, uniformly random one-hot actions, N(0,1) rewards, 5% dones) via
``ReplayBuffer.sample(batch_size, to_gpu=False)`` (norm_rews=True, as in
main.py).  By default sampling is EXCLUDED from the timing: a pool of samples
is drawn before timing and cycled.  ``--include-sampling`` draws a fresh
sample inside every timed update instead, as main.py does.

Shims (applied here, MAAC's files untouched):
  * ``logger``: main.py passes a tensorboardX SummaryWriter; update_policies
    calls ``logger.add_scalar`` unconditionally, so a logger is required.  We
    pass a no-op logger (add_scalar/add_scalars do nothing): every tensor the
    reference computes for logging is still computed, only the event-file
    writing is left out (tensorboardX is not a dependency here).
  * ``torch.nn.utils.clip_grad_norm`` (deprecated, FutureWarning per call in
    torch 2.x) is aliased to ``clip_grad_norm_``; the deprecated function is a
    pure pass-through to it, so the computation is identical.
Nothing else is needed on torch 2.13: ``torch.autograd.Variable`` is still a
pass-through, ``torch.FloatTensor(*shape)``/``Tensor(ndarray)`` still work, and
the in-place ``target_q -= ...`` is autograd-legal.  Note that
``Optimizer.zero_grad()`` now sets grads to None (0.3 zeroed them); every
parameter receives a gradient before each step, so results are the same.
"""
import argparse
import importlib
import importlib.machinery
import importlib.util
import itertools
import json
import os
import sys
import warnings

import numpy as np
import torch

from .timing import measure as time_calls

MAAC_COMMIT = "6174a01251251e6778c4ada26bc8d9cd930e3856"
MAAC_DIR = os.environ.get("MAAC_DIR", "")

# main.py defaults
DEFAULTS = dict(tau=0.001, pi_lr=0.001, q_lr=0.001, gamma=0.99,
                pol_hidden_dim=128, critic_hidden_dim=128, attend_heads=4,
                reward_scale=100.)
N_ACTIONS = 5

_maac = None  # cached (AttentionSAC, ReplayBuffer)


class NullLogger(object):
    """Stand-in for tensorboardX.SummaryWriter: accepts and drops scalars."""
    def add_scalar(self, *args, **kwargs):
        pass

    def add_scalars(self, *args, **kwargs):
        pass


def _apply_shims():
    cg = torch.nn.utils
    if getattr(cg.clip_grad_norm, "__name__", "") != "clip_grad_norm_":
        cg.clip_grad_norm = cg.clip_grad_norm_


def _package_from(root, name):
    """Register the top-level package ``name`` of directory ``root`` in ``sys.modules``, so that
    ``import name.sub`` (MAAC's own imports: ``from utils.misc import ...``) loads ``root/name/sub.py``.
    MAAC's ``utils`` and ``algorithms`` have no ``__init__.py``: they become packages whose
    ``__path__`` is that one directory."""
    directory = os.path.join(root, name)
    init = os.path.join(directory, "__init__.py")
    if os.path.isfile(init):
        spec = importlib.util.spec_from_file_location(name, init, submodule_search_locations=[directory])
    else:
        spec = importlib.machinery.ModuleSpec(name, None, is_package=True)
        spec.submodule_search_locations = [directory]
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    if spec.loader is not None:
        spec.loader.exec_module(module)
    return module


def _load_maac():
    """Import MAAC's top-level packages ``utils``/``algorithms`` without
    clobbering (or being clobbered by) same-named packages of the caller."""
    global _maac
    if _maac is not None:
        return _maac
    if not os.path.isfile(os.path.join(MAAC_DIR, "algorithms", "attention_sac.py")):
        raise FileNotFoundError("MAAC sources not found in %s" % MAAC_DIR)
    names = ("utils", "algorithms")
    mine = lambda k: any(k == n or k.startswith(n + ".") for n in names)  # noqa: E731
    saved = {k: sys.modules.pop(k) for k in list(sys.modules) if mine(k)}
    try:
        for name in names:
            _package_from(MAAC_DIR, name)
        sac = importlib.import_module("algorithms.attention_sac")
        buf = importlib.import_module("utils.buffer")
        for m in (sac, buf):
            assert os.path.abspath(m.__file__).startswith(MAAC_DIR), m.__file__
        _maac = (sac.AttentionSAC, buf.ReplayBuffer)
    finally:
        for k in [k for k in sys.modules if mine(k)]:
            del sys.modules[k]
        sys.modules.update(saved)
    return _maac


class _Space(object):
    def __init__(self, shape=None, n=None):
        self.shape, self.n = shape, n


class _FakeEnv(object):
    """Just the attributes AttentionSAC.init_from_env reads."""
    def __init__(self, agents, obs_dim):
        self.observation_space = [_Space(shape=(obs_dim,)) for _ in range(agents)]
        self.action_space = [_Space(n=N_ACTIONS) for _ in range(agents)]


def _fill_buffer(ReplayBuffer, agents, obs_dim, n, rng):
    rb = ReplayBuffer(n, agents, [obs_dim] * agents, [N_ACTIONS] * agents)
    for i in range(agents):
        rb.obs_buffs[i][:] = rng.standard_normal((n, obs_dim), dtype=np.float32)
        rb.next_obs_buffs[i][:] = rng.standard_normal((n, obs_dim), dtype=np.float32)
        rb.ac_buffs[i][:] = 0.0
        rb.ac_buffs[i][np.arange(n), rng.integers(0, N_ACTIONS, n)] = 1.0
        rb.rew_buffs[i][:] = rng.standard_normal(n, dtype=np.float32)
        rb.done_buffs[i][:] = (rng.random(n) < 0.05).astype(np.uint8)
    rb.filled_i = n
    rb.curr_i = 0
    return rb


def build(agents, obs_dim, batch_size=1024, buffer_fill=None, seed=0):
    """Return (model, replay_buffer, logger) set up as main.py does."""
    _apply_shims()
    AttentionSAC, ReplayBuffer = _load_maac()
    torch.manual_seed(seed)
    np.random.seed(seed)  # ReplayBuffer.sample uses np.random
    model = AttentionSAC.init_from_env(_FakeEnv(agents, obs_dim), **DEFAULTS)
    rb = _fill_buffer(ReplayBuffer, agents, obs_dim,
                      buffer_fill or max(4 * batch_size, 10000),
                      np.random.default_rng(seed))
    model.prep_training(device='cpu')
    return model, rb, NullLogger()


def _update(model, sample, logger):
    model.update_critic(sample, logger=logger)
    model.update_policies(sample, logger=logger)
    model.update_all_targets()


def measure(agents, obs_dim, batch_size=1024, seconds=3.0, warmup=1.0,
            include_sampling=False, buffer_fill=None, pool=8, seed=0,
            threads=1):
    """Timing of MAAC's reference update (see module doc): a
    :class:`benchmarks.timing.Timing`, whose ``per_second`` is updates/s."""
    torch.set_num_threads(threads)
    model, rb, logger = build(agents, obs_dim, batch_size, buffer_fill, seed)
    samples = itertools.cycle([rb.sample(batch_size, to_gpu=False) for _ in range(pool)])

    def step():
        s = rb.sample(batch_size, to_gpu=False) if include_sampling else next(samples)
        _update(model, s, logger)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        return time_calls(step, seconds, warmup=0, warmup_seconds=warmup)


def count_flops(agents, obs_dim, batch_size=1024, seed=0):
    """FLOPs of one update (after a first one that creates Adam's state), counted with
    ``torch.utils.flop_counter`` (matmul-like ops, forward and backward), as for our own rows."""
    from torch.utils.flop_counter import FlopCounterMode

    model, rb, logger = build(agents, obs_dim, batch_size, None, seed)
    sample = rb.sample(batch_size, to_gpu=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        _update(model, sample, logger)
        with FlopCounterMode(display=False) as counter:
            _update(model, sample, logger)
    return counter.get_total_flops()


def layer_gemm_rate(agents, obs_dim, batch_size=1024, seconds=3.0, seed=0):
    """``(calls/s, FLOPs)`` of one update's layer GEMMs replayed alone (:mod:`benchmarks.ad_hoc.gemm_replay`,
    which imports torch only): the update's rate if everything but its layer matrix products cost nothing."""
    from .ad_hoc.gemm_replay import is_layer_product, product_flops, record_products, replay_rate

    model, rb, logger = build(agents, obs_dim, batch_size, None, seed)
    sample = rb.sample(batch_size, to_gpu=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        _update(model, sample, logger)
        products = record_products(lambda: _update(model, sample, logger))
    layers = [p for p in products if is_layer_product(p)]
    return replay_rate(layers, seconds), sum(map(product_flops, layers))


def _foreign_modules():
    """Loaded modules of this project (the reference must run on its own code only)."""
    return sorted(k for k in sys.modules if k == "torchrl_damac" or k.startswith("torchrl_damac."))


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--agents", type=int, required=True)
    p.add_argument("--obs-dim", type=int, required=True)
    p.add_argument("--batch-size", type=int, default=1024)
    p.add_argument("--seconds", type=float, default=3.0)
    p.add_argument("--warmup", type=float, default=1.0,
                   help="warm-up seconds (untimed)")
    p.add_argument("--include-sampling", action="store_true",
                   help="time ReplayBuffer.sample inside each update")
    p.add_argument("--buffer-fill", type=int, default=None,
                   help="transitions in the buffer (default max(4*batch, 1e4))")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--maac-dir", default=None, help="the MAAC checkout (default: $MAAC_DIR)")
    p.add_argument("--gemms", action="store_true",
                   help="also time the update's layer GEMMs replayed alone (layer_gemms_per_s)")
    a = p.parse_args()
    if a.maac_dir:
        global MAAC_DIR
        MAAC_DIR = os.path.abspath(a.maac_dir)
    try:
        torch.set_num_interop_threads(1)
    except RuntimeError:
        pass
    timed = measure(a.agents, a.obs_dim, a.batch_size, a.seconds, a.warmup,
                    a.include_sampling, a.buffer_fill, seed=a.seed, threads=1)
    flops = count_flops(a.agents, a.obs_dim, a.batch_size, a.seed)
    gemms, layer_flops = (layer_gemm_rate(a.agents, a.obs_dim, a.batch_size, a.seconds, a.seed) if a.gemms
                          else (None, None))
    bad = _foreign_modules()
    if bad:
        sys.exit("the MAAC reference run imported this project's modules: %r" % bad)
    print(json.dumps({"agents": a.agents, "obs_dim": a.obs_dim,
                      "batch_size": a.batch_size,
                      "updates_per_s": round(timed.per_second, 3),
                      "iqr_over_median": round(timed.spread, 4),
                      "flops_per_update": flops,
                      "layer_gemms_per_s": None if gemms is None else round(gemms, 3),
                      "layer_flops_per_update": layer_flops,
                      "threads": torch.get_num_threads()}))


if __name__ == "__main__":
    main()
