"""The training loop: plain Python over TorchRL objects and an :class:`~torchrl_damac.algorithms.Algorithm`,
usable without Hydra. It never names a method: the algorithm says whether it learns off- or on-policy.

**Off-policy** (DAMAC, MAAC, MADDPG). Counting follows MAAC, whose hyperparameters the paper uses:
episodes and env steps are counted across all parallel rollouts; an *update cycle* of
``updates_per_cycle`` updates fires for every ``steps_per_update`` env steps collected, checked after
each parallel step, once the buffer holds one batch (earlier cycles are skipped, not deferred). Each
update is the algorithm's gradient step on a fresh uniform sample (for the actor-critics, Algorithm 1's
order: critic, then policies with the updated critic, then ``SoftUpdate``).

**On-policy** (COMA, MAPPO). The collector returns ``num_envs`` whole episodes; the algorithm learns
from that batch once (its own epochs and minibatches) and it is dropped. No replay buffer.

A run directory receives ``train.csv`` (one row per finished episode), ``eval.csv`` (one row per
greedy evaluation), ``eval_episodes.csv`` (one row per greedy episode of each evaluation),
``reward_curve.png``, ``heatmaps.png`` (first, middle and last evaluation),
``rollout.gif`` (a greedy episode of the final policy), ``trajectories/`` (evaluation positions),
``checkpoint.pt``, ``config.yaml`` and, at the end, ``policy.pt`` (the actor alone,
:func:`~torchrl_damac.train.policy.save_policy`), whatever the algorithm. A checkpoint holds weights,
targets, optimisers, the replay buffer, the env state and every RNG stream, so ``resume`` continues exactly:
K more episodes after a resume equal episodes K+1.. of an unbroken run. ``train.keep_checkpoints`` and
``train.keep_best`` keep earlier states too, as snapshots without the replay buffer (``checkpoints/``, see
:mod:`torchrl_damac.train.checkpoints`).

:mod:`torchrl_damac.train.callbacks` hooks code of your own into the loop, and metrics of your own into its
tables and logger.

With ``train.num_seeds=R`` the same loop trains R independent replicas (seeds ``seed .. seed+R-1``) side by
side, each writing those files into ``<run_dir>/seed<k>/`` (see :mod:`torchrl_damac.train.replicas`); the
counters (episodes, env steps, updates) are per replica, and equal across replicas.
"""
from __future__ import annotations

import dataclasses
import json
import os
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.utils import unravel_key
from torchrl.collectors import Collector
from torchrl.envs.utils import ExplorationType

from ..algorithms import build_algorithm
from ..analysis.plots import heatmap_stages, plot_heatmaps, plot_reward_curve
from ..runtime import tune_cpu_runtime
from .accounting import TRAIN_COLUMNS
from ..replica_layout import ReplicaLayout
from .builders import build_env, env_snapshot, is_vmas, restore_env, scenario_of, separate_episode_stream
from .callbacks import CallbackHub, adopt_header, build_callbacks
from .checkpoints import (BEST_INFO, BEST_POLICY, BEST_SNAPSHOT, SNAPSHOT_DIR, buffer_state,
                          drop_snapshots_after, is_snapshot, prune_snapshots, read_checkpoint, restore_buffer,
                          run_dir_of, snapshot_path, write_checkpoint)
from .config import VMAS, RunConfig
from .evaluation import (EVAL_COLUMNS, episode_track, evaluation_summary, greedy_rollout, heatmap_positions,
                         write_rollout_gif)
from ..analysis.video import episode_frames
from .replicas import accounting_state, build_replicated, load_accounting_state, replica_records
from .tables import rewind_logger

__all__ = ["Trainer", "TrainingInterrupted", "TRAIN_COLUMNS", "EVAL_COLUMNS"]


class TrainingInterrupted(Exception):
    """SIGTERM (a cluster's time limit) stopped :meth:`Trainer.train` at the end of the episodes in progress,
    after it saved a checkpoint: ``resume`` continues exactly. The app exits with :attr:`exit_code`."""

    exit_code = 128 + signal.SIGTERM  # the shell's code for a process ended by SIGTERM


class _StopOnSigterm:
    """While active, SIGTERM sets :attr:`requested` instead of ending the process (main thread only:
    elsewhere Python cannot install handlers, and SIGTERM keeps its default)."""

    def __init__(self):
        self.requested = False
        self._previous = None

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGTERM, self._handle)
        return self

    def _handle(self, signum, frame):
        self.requested = True

    def __exit__(self, *exc):
        if self._previous is not None:
            signal.signal(signal.SIGTERM, self._previous)
        return False


class Trainer:
    """Train any algorithm of :mod:`torchrl_damac.algorithms` on a navigation scenario.

    Args:
        cfg: the validated run configuration (``cfg.algo`` picks the algorithm).
        run_dir: where artifacts go (created).
        logger: an optional TorchRL logger (``CSVLogger``, ``WandbLogger``...) receiving the same scalars;
            with ``train.num_seeds=R > 1``, a sequence of R loggers (one per replica) or ``None``.
        callbacks: :class:`~torchrl_damac.train.callbacks.Callback` instances, fired after those
            ``train.callbacks`` names, in order.
    """

    def __init__(self, cfg: RunConfig, run_dir, logger=None, callbacks=()):
        self.cfg = cfg.validate()
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        t = cfg.train
        layout = self.layout = ReplicaLayout(t.num_seeds)  # replica-major batches of R = train.num_seeds
        R = layout.count
        torch.set_num_threads(t.threads)
        tune_cpu_runtime()  # flush denormals, keep freed memory (see torchrl_damac/runtime.py)
        torch.manual_seed(cfg.seed)
        self.env = build_env(cfg, R * cfg.env.num_envs, seed=cfg.seed)  # replica-major rollouts
        with separate_episode_stream(cfg.env.name == VMAS):  # the evaluation env leaves training's alone
            self.eval_env = build_env(cfg, R * t.eval_episodes, seed=t.eval_seed)
        if not is_vmas(self.eval_env):  # every replica on the single run's evaluation episodes (VMAS's
            self.eval_env.base_env.repeat_episodes = R  # replicas share one stream: integrations/vmas_task)
        #: our Scenario, or a VMAS task's description (the same attributes)
        self.scenario = scenario_of(self.env)
        spec = self.env.full_observation_spec_unbatched["agents", "observation"]
        n_actions = self.env.full_action_spec_unbatched["agents", "action"].space.n
        sizes = self._sizes = (self.scenario.n_agents, spec.shape[-1], n_actions, cfg.device)
        # replica r starts from the networks the single run of seed + r starts from
        self.algorithm = build_replicated(lambda **kw: build_algorithm(cfg.algo, *sizes, **kw), layout,
                                          cfg.seed)
        on_policy = self.algorithm.on_policy
        # on-policy: whole episodes per batch; off-policy: short batches, validated to divide an episode
        self.steps_per_batch = (
            self.scenario.max_steps if on_policy else cfg.steps_per_batch(self.scenario.max_steps))
        self.buffer = None if on_policy else layout.replay_buffer(t.buffer_size, t.batch_size, cfg.device)
        # what the algorithm does to every replay sample (MAAC: reward normalisation), as a TorchRL
        # replay-buffer transform: run on sample, its inverse on extend
        self.replay_transform = None if on_policy else self.algorithm.replay_transform(self.buffer.storage)
        if self.replay_transform is not None:
            self.buffer.append_transform(self.replay_transform)
        self.counters = {"episodes": 0, "env_steps": 0, "updates": 0, "wall_time": 0.0}
        self.records = replica_records(cfg, self.run_dir, self.scenario, layout, logger)
        for record in self.records:  # a resumed run's tables may hold callbacks' columns
            for table in (record.train_table, record.eval_table):
                adopt_header(table)
        self.hooks = CallbackHub([*build_callbacks(t.callbacks), *callbacks])
        self.best = None  # train.keep_best: {"episode", "return"} of the best evaluation so far
        #: the greedy rollout ``[R*E, T]`` of the latest evaluation (callbacks may read it)
        self.last_evaluation_rollout = None
        self._stored_keys = None
        self._resume_rng = None

    # one replica's records under the names of a single run (replica 0's when there are several)
    @property
    def logger(self):
        return self.records[0].logger

    @property
    def accounting(self):
        return self.records[0].accounting

    @property
    def train_table(self):
        return self.records[0].train_table

    @property
    def eval_table(self):
        return self.records[0].eval_table

    @property
    def eval_episode_table(self):
        return self.records[0].eval_episode_table

    # the algorithm's parts, under the names TorchRL users look for
    @property
    def loss(self):
        return self.algorithm.loss

    @property
    def actor(self):
        return self.algorithm.actor

    @property
    def optimisers(self) -> dict:
        return self.algorithm.optimisers

    @optimisers.setter
    def optimisers(self, value: dict) -> None:
        self.algorithm.optimisers = value

    @property
    def target_updater(self):
        return getattr(self.algorithm, "target_updater", None)

    # ------------------------------------------------------- off-policy updates
    def _update_cycles_due(self, env_steps_before: int, buffer_len_before: int, batch_shape) -> int:
        """Update cycles a collected batch ``[E, T]`` brings, counted per parallel step as MAAC does.

        After parallel step k (``k = 1..T``) the run has made ``s_k = env_steps_before + k E`` env steps
        and the buffer holds ``min(buffer_len_before + k E, capacity)`` transitions; a cycle fires for
        every multiple of ``steps_per_update`` in ``(s_{k-1}, s_k]`` if the buffer then holds one batch.
        MAAC skips, and does not defer, the cycles before that.
        """
        t = self.cfg.train
        envs, steps = batch_shape[0] // self.layout.count, batch_shape[-1]  # one replica's rollouts
        k = np.arange(1, steps + 1)
        after = env_steps_before + k * envs
        crossed = after // t.steps_per_update - (after - envs) // t.steps_per_update
        filled = np.minimum(buffer_len_before + k * envs, t.buffer_size) >= t.batch_size
        return int((crossed * filled).sum())

    def update(self) -> dict:
        """One off-policy update on one uniform replay sample (through the buffer's transform: rewards
        normalised if the algorithm asks, see :meth:`reward_statistics`), shaped by ``beta * lambda`` if
        lambda reaches the algorithm through the reward."""
        sample = self.buffer.sample()
        self.algorithm.shape_rewards(sample)  # the sample is a copy: the buffer keeps raw rewards
        out = self.algorithm.update(sample)
        self.counters["updates"] += out.get("gradient_steps", 1)
        return out

    def reward_statistics(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-agent mean and std (``[n, 1]`` each; ``[R, n, 1]`` for R replicas, each over its own column)
        of every reward the replay buffer holds, as MAAC normalises them (``numpy.std``, ddof 0; a std
        below 1e-8 counts as 1e-8): those the buffer's normalisation transform uses (cached until the next
        ``extend``), or computed now where the algorithm does not normalise."""
        transform = self.replay_transform or self.algorithm.reward_normalisation(self.buffer.storage)
        return transform.statistics()

    def _store(self, batch: TensorDictBase) -> None:
        if self._stored_keys is None:
            wanted = set(self.loss.in_keys) if hasattr(self.loss, "in_keys") else None
            if wanted is not None and self.algorithm.reward_shaping is not None:
                wanted |= {unravel_key(("next", "agents", "lambda"))}
            keys = batch.keys(True, True)
            self._stored_keys = [k for k in keys if wanted is None or k in wanted]
        # [R*E, T] -> [E*T] (or [E*T, R]: every replica's transitions in its own column)
        self.buffer.extend(self.layout.replay_items(batch.select(*self._stored_keys)))

    def _learn_off_policy(self, batch: TensorDictBase) -> list[dict]:
        cycles = self._update_cycles_due(self.counters["env_steps"], len(self.buffer), batch.shape)
        self._store(batch)
        self.counters["env_steps"] += batch.numel() // self.layout.count
        return [self.update() for _ in range(cycles * self.cfg.train.updates_per_cycle)]

    # -------------------------------------------------------- on-policy updates
    def _learn_on_policy(self, batch: TensorDictBase) -> list[dict]:
        """The algorithm learns from this batch of whole episodes ``[E, T]`` once."""
        self.counters["env_steps"] += batch.numel() // self.layout.count
        data = self.algorithm.shape_rewards(batch.clone()) if self.algorithm.reward_shaping else batch
        out = self.algorithm.update(data)
        self.counters["updates"] += out.get("gradient_steps", 1)
        return [out]

    # --------------------------------------------------------------- evaluation
    @torch.no_grad()
    def evaluate(self) -> list[tuple[dict, list[dict]]]:
        """Greedy episodes on the fixed evaluation seeds, per replica: ``[(eval.csv row, eval_episodes.csv
        rows)]``; saves their positions for the heatmaps."""
        data = greedy_rollout(self.eval_env, self.actor, self.scenario.max_steps, self.cfg.train.eval_seed)
        self.last_evaluation_rollout = data
        results = []
        for record, part in zip(self.records, self.layout.parts(data)):
            positions = heatmap_positions(part, self.cfg.train.heatmap_episodes)
            np.save(record.run_dir / "trajectories" / f"eval_{self.counters['episodes']:07d}.npy", positions)
            results.append(evaluation_summary(part, self.scenario, self.counters))
        return results

    # -------------------------------------------------------------- checkpoints
    def checkpoint_path(self) -> Path:
        return self.run_dir / "checkpoint.pt"

    def checkpoint_state(self, with_buffer: bool = True) -> dict:
        """Everything needed to continue exactly (the replay buffer only with ``with_buffer`` and
        ``train.checkpoint_buffer``)."""
        algo_state = self.algorithm.state_dict()
        state = {
            "config": dataclasses.asdict(self.cfg),
            "counters": dict(self.counters),
            "loss": algo_state["loss"],
            "optimisers": algo_state["optimisers"],
            "algorithm": algo_state["extra"],
            "env": env_snapshot(self.env),
            **accounting_state(self.records),
            "torch_rng": torch.get_rng_state(),
            "buffer": buffer_state(self.buffer) if with_buffer and self.cfg.train.checkpoint_buffer else None,
        }
        if self.cfg.train.keep_best:
            state["best"] = self.best
        return state

    def save_checkpoint(self) -> Path:
        """Write everything needed to continue exactly, atomically (a crash keeps the previous one)."""
        return write_checkpoint(self.checkpoint_state(), self.checkpoint_path())

    def save_snapshot(self) -> Path | None:
        """``train.keep_checkpoints``: ``checkpoints/episode_<N>.pt`` (the checkpoint's state without the
        replay buffer), then the oldest pruned. Taken just before the checkpoint of the same episode: a run
        killed in between takes it again on resume."""
        keep = self.cfg.train.keep_checkpoints
        if not keep:
            return None
        path = snapshot_path(self.run_dir, self.counters["episodes"])
        path.parent.mkdir(exist_ok=True)
        write_checkpoint(self.checkpoint_state(with_buffer=False), path)
        prune_snapshots(self.run_dir, keep)
        return path

    def _save_if_best(self, metrics: dict) -> None:
        """``train.keep_best``: ``checkpoints/best.pt``, ``best_policy.pt`` and ``best.json`` when this
        evaluation's mean return beats every earlier one (the untrained policy's, at episode 0, is not a
        candidate)."""
        episode = self.counters["episodes"]
        if not episode or (self.best is not None and metrics["return"] <= self.best["return"]):
            return
        self.best = {"episode": episode, "return": metrics["return"]}
        folder = self.run_dir / SNAPSHOT_DIR
        folder.mkdir(exist_ok=True)
        write_checkpoint(self.checkpoint_state(with_buffer=False), folder / BEST_SNAPSHOT)
        from .policy import save_policy

        save_policy(self.actor, dataclasses.replace(self.cfg, resume=None), folder / BEST_POLICY)
        _write_atomically(folder / BEST_INFO, lambda path: path.write_text(json.dumps(self.best) + "\n"))

    def load_policy(self, path) -> None:
        """Only the networks (and targets) of a checkpoint: for figures and evaluation, not to continue."""
        self.loss.load_state_dict(read_checkpoint(path, mmap=True)["loss"])

    def load_checkpoint(self, path) -> None:
        """Restore a :meth:`save_checkpoint`; drops metric rows logged after it."""
        state = read_checkpoint(path)
        if not is_snapshot(path) and run_dir_of(path).resolve() == self.run_dir.resolve():
            drop_snapshots_after(self.run_dir, int(state["counters"]["episodes"]))  # in place: as the tables
        self.best = self._loaded_best(state.get("best"))
        self.algorithm.load_state_dict({"loss": state["loss"], "optimisers": state["optimisers"],
                                        "extra": state.get("algorithm")})
        self.counters = dict(state["counters"])
        self.algorithm.set_env_steps(self.counters["env_steps"])
        restore_env(self.env, state["env"])
        load_accounting_state(self.records, state)
        if self.buffer is not None:
            restore_buffer(self.buffer, state["buffer"])
        self._resume_rng = state["torch_rng"]
        episode = self.counters["episodes"]
        for record in self.records:
            logged_through = max(record.train_table.last_episode(), record.eval_table.last_episode())
            record.train_table.truncate_after(episode)
            record.eval_table.truncate_after(episode)
            record.eval_episode_table.truncate_after(episode)
            record.logger_skip_through = rewind_logger(record.logger, episode, logged_through)

    def _loaded_best(self, best):
        """The best evaluation a checkpoint recorded, if this run directory's ``best.pt`` is that one
        (else ``None``: the next evaluation writes it)."""
        info = self.run_dir / SNAPSHOT_DIR / BEST_INFO
        if best is None or not info.exists() or json.loads(info.read_text())["episode"] != best["episode"]:
            return None
        return best

    # ---------------------------------------------------------------- callbacks
    def log_extra(self, values: dict) -> None:
        """Scalars for the row being logged: the evaluation's eval.csv row inside ``on_evaluation_end``, else
        the train.csv rows of the next episodes that end (the latest value of each key). A list of R values
        gives each of ``train.num_seeds=R`` seeds its own."""
        self.hooks.log_extra(values)

    @property
    def callbacks(self) -> list:
        return self.hooks.callbacks

    # --------------------------------------------------------------------- run
    def _record_evaluation(self) -> dict:
        """Evaluate; returns the metrics (of replica 0 when there are several: all go to their tables)."""
        results = self.evaluate()
        self.hooks.clear("eval")
        self.hooks.fire(self, "on_evaluation_end", results[0][0], phase="eval")
        episode = self.counters["episodes"]
        for r, (record, (metrics, episodes)) in enumerate(zip(self.records, results)):
            metrics = self.hooks.with_extras(metrics, "eval", r)
            record.log("eval", metrics)  # the logger first: it never lacks a row the tables hold
            if (self.cfg.train.log_video and record.logger is not None
                    and episode > record.logger_skip_through):
                record.logger.log_video("eval/rollout", self._evaluation_video(r), step=episode)
            for row in episodes:
                record.eval_episode_table.append(row)
            self.hooks.append(record.eval_table, metrics, "eval")
        if self.cfg.train.keep_best:
            self._save_if_best(results[0][0])
        return results[0][0]

    def _evaluation_video(self, replica: int, frames: int = 100) -> torch.Tensor:
        """The first greedy episode of replica ``replica``'s latest evaluation as ``uint8 [1, T', 3, H, W]``
        (TorchRL's ``log_video`` layout), about ``frames`` frames, as ``rollout.gif`` draws it."""
        first = self.layout.parts(self.last_evaluation_rollout)[replica][0]  # [T]
        images = episode_frames(self.scenario, *episode_track(first), every=max(1, first.shape[0] // frames))
        return torch.from_numpy(np.ascontiguousarray(images)).permute(0, 3, 1, 2).unsqueeze(0)

    def planned_episodes(self) -> int:
        """The episodes the run trains: ``train.episodes`` rounded up to whole batches of ``env.num_envs``
        (the parallel rollouts end their episodes together)."""
        envs = self.cfg.env.num_envs
        return -(-self.cfg.train.episodes // envs) * envs

    def start_notes(self) -> list[str]:
        """One-line notes for the start of :meth:`train`, from the config and the counters: a budget that is
        not what ``train.episodes`` says, and an off-policy run whose replay never allows an update."""
        t, envs, notes = self.cfg.train, self.cfg.env.num_envs, []
        planned = self.planned_episodes()
        if planned != t.episodes:
            notes.append(f"damac-train: train.episodes={t.episodes} trains {planned}: episodes end in "
                         f"batches of env.num_envs={envs} (use a multiple of {envs})")
        # parallel steps to go
        steps = (planned - self.counters["episodes"]) // envs * self.scenario.max_steps
        if self.algorithm.on_policy or steps <= 0 or self.counters["updates"]:
            return notes
        shape = (self.layout.count * envs, steps)
        if self._update_cycles_due(self.counters["env_steps"], len(self.buffer), shape) == 0:
            collected = min(len(self.buffer) + steps * envs, t.buffer_size)
            if collected < t.batch_size:
                why = f"train.batch_size={t.batch_size} > the {collected} transitions it collects"
            else:
                why = (f"train.steps_per_update={t.steps_per_update}: no cycle falls after the buffer holds "
                       "one batch")
            notes.append(f"damac-train: warning: this run makes no update: {why}")
        return notes

    def train(self) -> dict:
        """Run until ``train.episodes`` episodes (rounded up to whole batches of ``env.num_envs``); returns
        the last evaluation's metrics.

        On SIGTERM it finishes the episodes in progress, saves a checkpoint and raises
        :class:`TrainingInterrupted` (the end-of-run files are then left to the resumed run).
        """
        cfg, t = self.cfg, self.cfg.train
        if self.counters["episodes"] >= t.episodes:  # a checkpoint that holds them all: only the end is left
            self.finish()
            self.hooks.fire(self, "on_train_end", {})
            return {}
        for note in self.start_notes():
            print(note, file=sys.stderr, flush=True)
        learn = self._learn_on_policy if self.algorithm.on_policy else self._learn_off_policy
        collector = Collector(
            self.env, self.actor, frames_per_batch=self.env.batch_size[0] * self.steps_per_batch,
            total_frames=-1,
            exploration_type=ExplorationType.RANDOM, auto_register_policy_transforms=False,
        )
        if self._resume_rng is not None:
            torch.set_rng_state(self._resume_rng)  # after the collector's construction, which may draw
        desc = f"{cfg.algo.name} {self.scenario.name} beta={cfg.algo.beta}"
        progress = _progress(t.progress, t.episodes, self.counters["episodes"], desc)
        last_eval, next_eval, next_ckpt = (
            None, self._next_multiple(t.eval_every), self._next_multiple(t.checkpoint_every))
        start = time.perf_counter() - self.counters["wall_time"]
        if self.counters["episodes"] == 0:  # the untrained policy: the curve's start and heatmap (a)
            last_eval = self._record_evaluation()
        self.algorithm.set_env_steps(self.counters["env_steps"])
        it = iter(collector)
        stop = _StopOnSigterm()
        try:
            stop.__enter__()
            while self.counters["episodes"] < t.episodes:
                with torch.no_grad():
                    batch = next(it)
                self.hooks.fire(self, "on_batch_collected", batch)
                losses = learn(batch)
                if losses:
                    self.hooks.fire(self, "on_update", losses)
                self.algorithm.set_env_steps(self.counters["env_steps"])  # schedules for the next batch
                self.counters["wall_time"] = time.perf_counter() - start
                rows = []
                for r, (record, part) in enumerate(zip(self.records, self.layout.parts(batch))):
                    counters = dict(self.counters)  # each replica counts its own (equal) episodes
                    ended = record.accounting.add(part, losses, counters)
                    rows = [self.hooks.with_extras(row, "train", r) for row in ended]
                    for row in rows:
                        record.log("train", row)
                        self.hooks.append(record.train_table, row, "train")
                self.counters["episodes"] = counters["episodes"]
                if not rows:
                    continue
                self.hooks.clear("train")
                episodes = self.counters["episodes"]
                progress.update(len(rows))
                progress.set_postfix(
                    ret=f"{np.mean([r['return'] for r in rows]):.1f}",
                    sps=f"{self.counters['env_steps'] / max(self.counters['wall_time'], 1e-9):.0f}",
                    ups=f"{self.counters['updates'] / max(self.counters['wall_time'], 1e-9):.1f}",
                    refresh=False)
                finished = episodes >= t.episodes
                if finished or (t.eval_every and episodes >= next_eval):
                    last_eval = self._record_evaluation()
                    next_eval = self._next_multiple(t.eval_every)
                saved = finished or (t.checkpoint_every and episodes >= next_ckpt)
                if saved:
                    self.save_snapshot()
                    self.save_checkpoint()
                    next_ckpt = self._next_multiple(t.checkpoint_every)
                if stop.requested:  # SIGTERM: a safe point (episodes just ended, as at every checkpoint)
                    if not saved:
                        self.save_checkpoint()
                    raise TrainingInterrupted(
                        f"SIGTERM: stopped after episode {episodes} of {self.planned_episodes()}, "
                        f"checkpoint saved; continue with resume={self.run_dir} (or resume=auto)")
        finally:
            stop.__exit__()
            progress.close()
            collector.shutdown()
        self.finish()
        self.hooks.fire(self, "on_train_end", last_eval or {})
        return last_eval or {}

    def finish(self) -> None:
        """The end-of-run files: the figures, ``policy.pt``, then ``finished.json`` (last, so that a run
        killed in between has none and a resume writes them again). Idempotent: a second call writes the
        same files."""
        self.write_figures()
        self.write_policies()
        if self.counters["episodes"] >= self.cfg.train.episodes:
            self._write_finished_marker()

    def write_policies(self) -> list[Path]:
        """``policy.pt`` (:func:`~torchrl_damac.train.policy.save_policy`: the actor and the single run's
        config) in the run directory, or in each ``seed<k>/`` with that seed's own rows of the replicated
        actor for ``train.num_seeds > 1``."""
        from .policy import POLICY_FILE, _replica_slice, save_policy

        if self.layout.count == 1:
            return [save_policy(self.actor, dataclasses.replace(self.cfg, resume=None),
                                self.run_dir / POLICY_FILE)]
        with torch.random.fork_rng():  # building a network draws its initial weights: the run's RNG is kept
            single = build_algorithm(self.cfg.algo, *self._sizes).actor
        replicated, shapes = self.actor.state_dict(), single.state_dict()
        paths = []
        for r, record in enumerate(self.records):
            single.load_state_dict(_replica_slice(replicated, shapes, self.layout.count, r))
            cfg = dataclasses.replace(self.cfg, seed=record.seed, resume=None,
                                      train=dataclasses.replace(self.cfg.train, num_seeds=1))
            paths.append(save_policy(single, cfg, record.run_dir / POLICY_FILE))
        return paths

    def _write_finished_marker(self) -> None:
        """``finished.json``: the run trained all its episodes (``resume=auto`` then skips it, checkpoint or
        not), and where it was made (:func:`~torchrl_damac.train.provenance.provenance`: commit, machine,
        versions); each replica's first, the run directory's last, each written atomically."""
        from .checkpoints import FINISHED_MARKER

        from .provenance import provenance

        done = {k: self.counters[k] for k in ("episodes", "env_steps", "updates") if k in self.counters}
        done["provenance"] = provenance(str(self.cfg.device))
        replica_dirs = [r.run_dir for r in self.records if r.run_dir != self.run_dir]
        for run_dir in [*replica_dirs, self.run_dir]:
            _write_atomically(run_dir / FINISHED_MARKER,
                              lambda path: path.write_text(json.dumps(done) + "\n"))

    def _next_multiple(self, every: int) -> int:
        if not every:
            return 1 << 62
        return (self.counters["episodes"] // every + 1) * every

    # ----------------------------------------------------------------- figures
    def write_figures(self) -> None:
        """The reward curve, the early / middle / late heatmaps and ``rollout.gif`` (the current policy), or
        the subset ``train.figures`` names."""
        which = self.cfg.train.figures
        if which == "all":
            self._write_curves_and_heatmaps()
        if which in ("all", "rollout"):
            self.write_rollout_gif()

    def _write_curves_and_heatmaps(self) -> None:
        """Per replica: ``reward_curve.png`` and ``heatmaps.png`` (first, middle and last evaluation)."""
        for record in self.records:
            title = (f"{self.algorithm.title} on {self.scenario.name}, beta={self.cfg.algo.beta}, "
                     f"seed={record.seed}")
            _write_atomically(record.run_dir / "reward_curve.png", lambda path: plot_reward_curve(
                record.train_table.read(), record.eval_table.read(), path, title))
            files = sorted((record.run_dir / "trajectories").glob("eval_*.npy"))
            if files:
                stages = heatmap_stages(len(files))
                note = "" if len(stages) == 3 else (
                    f"only {len(files)} evaluation(s): too short a run for three stages (train.eval_every)")
                labels = [f"{stage}: after {int(files[k].stem.split('_')[1])} episodes"
                          for stage, k in stages]
                _write_atomically(record.run_dir / "heatmaps.png", lambda path: plot_heatmaps(
                    self.scenario, [np.load(files[k]) for _, k in stages], labels, path, note=note))

    @torch.no_grad()
    def write_rollout_gif(self, path=None, frames: int = 100) -> Path:
        """``rollout.gif`` (per replica): the first greedy evaluation episode of the current policy, about
        ``frames`` frames; returns the (first replica's) path."""
        data = greedy_rollout(self.eval_env, self.actor, self.scenario.max_steps, self.cfg.train.eval_seed)
        paths = [write_rollout_gif(self.scenario, part, path or record.run_dir / "rollout.gif", frames)
                 for record, part in zip(self.records, self.layout.parts(data))]
        return paths[0]


def _write_atomically(path: Path, write) -> Path:
    """``write(tmp)`` into a temporary file beside ``path`` (same suffix: the format follows it), then
    rename it onto ``path``: a run killed meanwhile leaves the previous file or none, never half of one."""
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.partial{path.suffix}")
    write(tmp)
    os.replace(tmp, path)
    return path


def _progress(enabled: bool, total: int, initial: int, desc: str):
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=initial, desc=desc, unit="ep", disable=not enabled, dynamic_ncols=True)
