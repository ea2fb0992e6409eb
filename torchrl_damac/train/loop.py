"""The training loop: plain Python over TorchRL objects, usable without Hydra.

Counting follows MAAC, whose hyperparameters the paper uses: episodes and env steps are counted
across all parallel rollouts; an *update cycle* of ``updates_per_cycle`` gradient steps fires for every
``steps_per_update`` env steps collected, checked after each parallel step, once the buffer holds one
batch (earlier cycles are skipped, not deferred). A gradient step follows Algorithm 1: the critic
steps on a fresh uniform batch, the policies then step on the same batch with the updated critic, and
``SoftUpdate`` moves both targets.

A run directory receives ``train.csv`` (one row per finished episode), ``eval.csv`` (one row per
greedy evaluation), ``reward_curve.png``, ``heatmaps.png`` (first, middle and last evaluation),
``rollout.gif`` (a greedy episode of the final policy),
``trajectories/`` (evaluation positions), ``checkpoint.pt`` and ``config.yaml``. A checkpoint holds
weights, targets, optimisers, the replay buffer, the env state and every RNG stream, so
``resume`` continues exactly: K more episodes after a resume equal episodes K+1.. of an unbroken run.
"""
from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.utils import unravel_key
from torchrl.collectors import Collector
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ..analysis.episodes import step_quantities
from ..analysis.plots import plot_heatmaps, plot_reward_curve
from ..analysis.video import episode_frames, write_gif
from ..runtime import tune_cpu_runtime
from .builders import build_buffer, build_env, build_loss, build_optimisers
from .config import RunConfig
from .tables import CsvTable, rewind_logger

__all__ = ["Trainer", "TRAIN_COLUMNS", "EVAL_COLUMNS"]

TRAIN_COLUMNS = ("episode", "env_steps", "updates", "return", "success", "collisions", "lambda",
                 "loss_actor", "loss_qvalue", "td_error", "advantage", "entropy", "wall_time")
EVAL_COLUMNS = ("episode", "env_steps", "updates", "return", "return_std", "success", "collisions", "lambda")
# entropy: mean policy entropy over the batch; near 0 means the policies have collapsed to one action


class Trainer:
    """Train DAMAC on a navigation scenario.

    Args:
        cfg: the validated run configuration.
        run_dir: where artifacts go (created).
        logger: an optional TorchRL logger (``CSVLogger``, ``WandbLogger``...) receiving the same scalars.
    """

    def __init__(self, cfg: RunConfig, run_dir, logger=None):
        self.cfg = cfg.validate()
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        (self.run_dir / "trajectories").mkdir(exist_ok=True)
        self.logger = logger
        t = cfg.train
        torch.set_num_threads(t.threads)
        tune_cpu_runtime()  # flush denormals, keep freed memory (see torchrl_damac/runtime.py)
        torch.manual_seed(cfg.seed)
        self.env = build_env(cfg, cfg.env.num_envs, seed=cfg.seed)
        self.eval_env = build_env(cfg, t.eval_episodes, seed=t.eval_seed)
        self.scenario = self.env.base_env.scenario
        self.steps_per_batch = cfg.steps_per_batch(self.scenario.max_steps)  # validated to divide it
        spec = self.env.full_observation_spec_unbatched["agents", "observation"]
        n_actions = self.env.full_action_spec_unbatched["agents", "action"].space.n
        self.loss = build_loss(cfg, self.scenario.n_agents, spec.shape[-1], n_actions)
        self.actor = self.loss.actor_network
        self.optimisers, self.target_updater = build_optimisers(cfg, self.loss)
        self.buffer = build_buffer(cfg)
        self.counters = {"episodes": 0, "env_steps": 0, "updates": 0, "wall_time": 0.0}
        self._accum = None  # per-env sums over the running episodes
        self._last_losses = {}
        self.train_table = CsvTable(self.run_dir / "train.csv", TRAIN_COLUMNS)
        self.eval_table = CsvTable(self.run_dir / "eval.csv", EVAL_COLUMNS)
        self._stored_keys = None
        self._reward_stats = None  # (mean, std) of the buffer's rewards, see reward_statistics
        self._logger_skip_through = -1  # episodes the logger already holds (set on resume)

    # ------------------------------------------------------------------ updates
    def _update_cycles_due(self, env_steps_before: int, buffer_len_before: int, batch_shape) -> int:
        """Update cycles a collected batch ``[E, T]`` brings, counted per parallel step as MAAC does.

        After parallel step k (``k = 1..T``) the run has made ``s_k = env_steps_before + k E`` env steps
        and the buffer holds ``min(buffer_len_before + k E, capacity)`` transitions; a cycle fires for
        every multiple of ``steps_per_update`` in ``(s_{k-1}, s_k]`` if the buffer then holds one batch.
        MAAC skips, and does not defer, the cycles before that.
        """
        t = self.cfg.train
        envs, steps = batch_shape[0], batch_shape[-1]
        k = np.arange(1, steps + 1)
        after = env_steps_before + k * envs
        crossed = after // t.steps_per_update - (after - envs) // t.steps_per_update
        filled = np.minimum(buffer_len_before + k * envs, t.buffer_size) >= t.batch_size
        return int((crossed * filled).sum())

    def update(self) -> dict:
        """One gradient step in Algorithm 1's order on one uniform batch.

        The critic steps on eq. 2 first; the policies then step on eq. 3 with the *updated* critic on
        the same batch (as MAAC's ``update_critic`` -> ``update_policies``); then ``SoftUpdate`` moves
        both targets. ``DAMACLoss.forward`` computes both terms with the critic before its step, which
        is a different update (a review measured a 24% relative difference in the actor gradient).
        """
        sample = self.buffer.sample()
        if self.cfg.algo.normalise_rewards:
            mean, std = self.reward_statistics()
            key = self._reward_key()
            reward = sample.get(key)  # [batch, n, 1]
            sample.set(key, (reward - mean) / std)  # a new tensor: the buffer keeps raw rewards
        loss_qvalue, critic_meta = self.loss.qvalue_loss(sample)
        self._step("critic", loss_qvalue, "qvalue_network_params")
        loss_actor, actor_meta = self.loss.actor_loss(sample)
        self._step("actor", loss_actor, "actor_network_params")
        self.target_updater.step()
        self.counters["updates"] += 1
        return {"loss_actor": float(loss_actor.detach()), "loss_qvalue": float(loss_qvalue.detach()),
                "td_error": float(critic_meta["td_error"].abs().mean()),
                "advantage": float(actor_meta["advantage"].mean()),
                "entropy": float(actor_meta["entropy"].mean())}

    def _step(self, optimiser: str, loss: torch.Tensor, params: str) -> None:
        """Backpropagate ``loss``, clip the gradient of ``self.loss.<params>`` if asked, step ``optimiser``."""
        opt = self.optimisers[optimiser]
        opt.zero_grad(set_to_none=True)
        loss.backward()
        if self.cfg.algo.max_grad_norm is not None:
            torch.nn.utils.clip_grad_norm_(list(getattr(self.loss, params).values(True, True)),
                                           self.cfg.algo.max_grad_norm)
        opt.step()

    def _reward_key(self) -> tuple:
        """The loss's reward key under ``"next"``, where transitions hold r_t."""
        return unravel_key(("next", self.loss.tensor_keys.reward))

    def reward_statistics(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-agent mean and std (``[n, 1]`` each) of every reward the replay buffer holds, as MAAC
        normalises them (``numpy.std``, ddof 0; a std below 1e-8 counts as 1e-8).

        Computed from the storage itself, so it is exact whatever the buffer has overwritten; cached
        until the next ``extend``.
        """
        if self._reward_stats is None:
            storage = self.buffer.storage
            # LazyTensorStorage fills slots 0..len-1 in order and then wraps, so its first len(storage)
            # slots are exactly what it holds; _storage is the preallocated TensorDict behind it
            rewards = storage._storage.get(self._reward_key())[: len(storage)]  # [N, n, 1]
            mean = rewards.mean(0)
            std = rewards.std(0, correction=0).clamp_min(1e-8)
            self._reward_stats = (mean, std)
        return self._reward_stats

    # --------------------------------------------------------------- collection
    def _store(self, batch: TensorDictBase) -> None:
        if self._stored_keys is None:
            wanted = set(self.loss.in_keys) if hasattr(self.loss, "in_keys") else None
            keys = batch.keys(True, True)
            self._stored_keys = [k for k in keys if wanted is None or k in wanted]
        self.buffer.extend(batch.select(*self._stored_keys).reshape(-1))
        self._reward_stats = None

    def _account(self, batch: TensorDictBase, losses: list[dict]) -> list[dict]:
        """Add a batch ``[E, T]`` to the running episode sums; return one row per finished episode."""
        q = step_quantities(batch, self.scenario.agent_radius, self.scenario.goal_radius)
        sums = {k: v.sum(-1) for k, v in q.items() if k != "at_goal"}  # [E]
        if self._accum is None:
            self._accum = {k: torch.zeros_like(v) for k, v in sums.items()}
        for k, v in sums.items():
            self._accum[k] += v
        if losses:
            self._last_losses = {k: float(np.mean([d[k] for d in losses if k in d])) for k in losses[0]}
        done = batch.get(("next", "done"))[..., -1, 0]  # episodes end on a batch's last step (lockstep envs)
        if not bool(done.any()):
            return []
        steps = self.scenario.max_steps
        rows = []
        for e in torch.nonzero(done).flatten().tolist():
            self.counters["episodes"] += 1
            rows.append({
                "episode": self.counters["episodes"], "env_steps": self.counters["env_steps"],
                "updates": self.counters["updates"], "return": float(self._accum["reward"][e]),
                "success": float(q["at_goal"][e, -1]), "collisions": float(self._accum["collisions"][e]),
                "lambda": float(self._accum["lambda"][e] / steps) if "lambda" in self._accum else "",
                "wall_time": self.counters["wall_time"], **self._last_losses,
            })
        for v in self._accum.values():
            v[done] = 0
        return rows

    # --------------------------------------------------------------- evaluation
    @torch.no_grad()
    def evaluate(self) -> dict:
        """Greedy episodes on the fixed evaluation seeds; returns the metrics and the positions."""
        env = self.eval_env
        env.set_seed(self.cfg.train.eval_seed)
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            data = env.rollout(self.scenario.max_steps, self.actor, break_when_any_done=False)
        q = step_quantities(data, self.scenario.agent_radius, self.scenario.goal_radius)
        returns = q["reward"].sum(-1)  # [E]
        metrics = {
            "episode": self.counters["episodes"], "env_steps": self.counters["env_steps"],
            "updates": self.counters["updates"], "return": float(returns.mean()),
            "return_std": float(returns.std()) if returns.numel() > 1 else 0.0,
            "success": float(q["at_goal"][:, -1].mean()), "collisions": float(q["collisions"].sum(-1).mean()),
            "lambda": float(q["lambda"].mean()) if "lambda" in q else "",
        }
        n_heat = min(self.cfg.train.heatmap_episodes, data.shape[0])
        positions = data.get(("next", "agents", "position"))[:n_heat].cpu().numpy()
        np.save(self.run_dir / "trajectories" / f"eval_{self.counters['episodes']:07d}.npy", positions)
        return metrics

    # -------------------------------------------------------------- checkpoints
    def checkpoint_path(self) -> Path:
        return self.run_dir / "checkpoint.pt"

    def save_checkpoint(self) -> Path:
        """Write everything needed to continue exactly, atomically (a crash keeps the previous one)."""
        state = {
            "config": dataclasses.asdict(self.cfg),
            "counters": dict(self.counters),
            "loss": self.loss.state_dict(),
            "optimisers": {k: o.state_dict() for k, o in self.optimisers.items()},
            "env": self.env.base_env.snapshot(),
            "accum": self._accum,
            "last_losses": self._last_losses,
            "torch_rng": torch.get_rng_state(),
            "buffer": None,
        }
        if self.cfg.train.checkpoint_buffer and len(self.buffer):
            storage = self.buffer.storage
            state["buffer"] = {"data": storage[: len(storage)].clone(), "writer": self.buffer._writer.state_dict()}
        path = self.checkpoint_path()
        tmp = path.with_suffix(".tmp")
        torch.save(state, tmp)
        os.replace(tmp, path)
        return path

    def load_policy(self, path) -> None:
        """Only the networks (and targets) of a checkpoint: for figures and evaluation, not to continue."""
        self.loss.load_state_dict(torch.load(path, mmap=True, weights_only=False, map_location="cpu")["loss"])

    def load_checkpoint(self, path) -> None:
        """Restore a :meth:`save_checkpoint`; drops metric rows logged after it."""
        path = Path(path)
        if path.is_dir():
            path = path / "checkpoint.pt"
        if not path.exists():
            raise FileNotFoundError(f"resume={str(path)!r}: no checkpoint there (expected a run directory "
                                    f"holding checkpoint.pt, or the file itself)")
        state = torch.load(path, weights_only=False)
        self.loss.load_state_dict(state["loss"])
        for k, o in self.optimisers.items():
            o.load_state_dict(state["optimisers"][k])
        self.counters = dict(state["counters"])
        self.env.base_env.restore(state["env"])
        self._accum = state["accum"]
        self._last_losses = state["last_losses"]
        if state["buffer"] is not None:
            self.buffer.extend(state["buffer"]["data"])
            self.buffer._writer.load_state_dict(state["buffer"]["writer"])
        self._resume_rng = state["torch_rng"]
        episode = self.counters["episodes"]
        logged_through = max(self.train_table.last_episode(), self.eval_table.last_episode())
        self.train_table.truncate_after(episode)
        self.eval_table.truncate_after(episode)
        self._logger_skip_through = rewind_logger(self.logger, episode, logged_through)

    # --------------------------------------------------------------------- run
    def _log(self, prefix: str, row: dict) -> None:
        if self.logger is None or row["episode"] <= self._logger_skip_through:
            return  # the logger holds this episode from before a resume (see rewind_logger)
        for k, v in row.items():
            if k != "episode" and isinstance(v, (int, float)):
                self.logger.log_scalar(f"{prefix}/{k}", v, step=int(row["episode"]))

    def train(self) -> dict:
        """Run until ``train.episodes`` episodes; returns the last evaluation's metrics."""
        cfg, t = self.cfg, self.cfg.train
        E = cfg.env.num_envs
        collector = Collector(
            self.env, self.actor, frames_per_batch=E * self.steps_per_batch, total_frames=-1,
            exploration_type=ExplorationType.RANDOM, auto_register_policy_transforms=False,
        )
        if getattr(self, "_resume_rng", None) is not None:
            torch.set_rng_state(self._resume_rng)  # after the collector's construction, which may draw
        progress = _progress(t.progress, t.episodes, self.counters["episodes"], f"{self.scenario.name} beta={cfg.algo.beta}")
        last_eval, next_eval, next_ckpt = None, self._next_multiple(t.eval_every), self._next_multiple(t.checkpoint_every)
        start = time.perf_counter() - self.counters["wall_time"]
        if self.counters["episodes"] == 0:  # the untrained policy: the curve's start and heatmap (a)
            last_eval = self.evaluate()
            self._log("eval", last_eval)  # the logger first: it never lacks a row the tables hold
            self.eval_table.append(last_eval)
        it = iter(collector)
        try:
            while self.counters["episodes"] < t.episodes:
                with torch.no_grad():
                    batch = next(it)
                cycles = self._update_cycles_due(self.counters["env_steps"], len(self.buffer), batch.shape)
                self._store(batch)
                self.counters["env_steps"] += batch.numel()
                losses = [self.update() for _ in range(cycles * t.updates_per_cycle)]
                self.counters["wall_time"] = time.perf_counter() - start
                rows = self._account(batch, losses)
                for row in rows:
                    self._log("train", row)
                    self.train_table.append(row)
                if not rows:
                    continue
                episodes = self.counters["episodes"]
                progress.update(len(rows))
                progress.set_postfix(ret=f"{np.mean([r['return'] for r in rows]):.1f}",
                                     sps=f"{self.counters['env_steps'] / max(self.counters['wall_time'], 1e-9):.0f}",
                                     ups=f"{self.counters['updates'] / max(self.counters['wall_time'], 1e-9):.1f}",
                                     refresh=False)
                finished = episodes >= t.episodes
                if finished or (t.eval_every and episodes >= next_eval):
                    last_eval = self.evaluate()
                    self._log("eval", last_eval)
                    self.eval_table.append(last_eval)
                    next_eval = self._next_multiple(t.eval_every)
                if finished or (t.checkpoint_every and episodes >= next_ckpt):
                    self.save_checkpoint()
                    next_ckpt = self._next_multiple(t.checkpoint_every)
        finally:
            progress.close()
            collector.shutdown()
        self.write_figures()
        return last_eval or {}

    def _next_multiple(self, every: int) -> int:
        if not every:
            return 1 << 62
        return (self.counters["episodes"] // every + 1) * every

    def write_figures(self) -> None:
        """The reward curve, the early / middle / late heatmaps and ``rollout.gif`` (the current policy)."""
        title = f"DAMAC on {self.scenario.name}, beta={self.cfg.algo.beta}, seed={self.cfg.seed}"
        plot_reward_curve(self.train_table.read(), self.eval_table.read(), self.run_dir / "reward_curve.png", title)
        files = sorted((self.run_dir / "trajectories").glob("eval_*.npy"))
        if files:
            stages = _distinct_stages(len(files))
            note = "" if len(stages) == 3 else (
                f"only {len(files)} evaluation(s): too short a run for three stages (train.eval_every)")
            labels = [f"{stage}: after {int(files[k].stem.split('_')[1])} episodes" for stage, k in stages]
            plot_heatmaps(self.scenario, [np.load(files[k]) for _, k in stages], labels,
                          self.run_dir / "heatmaps.png", note=note)
        self.write_rollout_gif()

    @torch.no_grad()
    def write_rollout_gif(self, path=None, frames: int = 100) -> Path:
        """``rollout.gif``: the first greedy evaluation episode of the current policy, about ``frames`` frames."""
        env, steps = self.eval_env, self.scenario.max_steps
        env.set_seed(self.cfg.train.eval_seed)
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            data = env.rollout(steps, self.actor, break_when_any_done=False)
        first = data[0]  # [T] of the first evaluation env
        positions = torch.cat((first.get(("agents", "position"))[:1], first.get(("next", "agents", "position"))))
        goals = torch.cat((first.get(("agents", "goal"))[:1], first.get(("agents", "goal"))))  # [T + 1, n, 2]
        images = episode_frames(self.scenario, positions.cpu().numpy(), goals.cpu().numpy(),
                                every=max(1, steps // frames))
        return write_gif(images, path or self.run_dir / "rollout.gif")


def _distinct_stages(n_evaluations: int) -> list[tuple[str, int]]:
    """Which evaluations the heatmaps show: first, middle and last, each once."""
    picks = {"(a) early": 0, "(b) middle": n_evaluations // 2, "(c) late": n_evaluations - 1}
    stages, seen = [], set()
    for stage, k in picks.items():
        if k not in seen:
            seen.add(k)
            stages.append((stage, k))
    return stages


def _progress(enabled: bool, total: int, initial: int, desc: str):
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=initial, desc=desc, unit="ep", disable=not enabled, dynamic_ncols=True)
