"""Evaluate a trained run: ``damac-eval RUN_DIR [--episodes N] [--seed S] [--stochastic] [--out DIR]``.

Loads the run's config and policy (:func:`~torchrl_damac.train.policy.load_policy`: its ``policy.pt``, else
its ``checkpoint.pt``), plays ``N`` episodes in parallel from seed ``S`` (default: the run's own evaluation
episodes, ``train.eval_episodes`` from ``train.eval_seed``), greedily (argmax, as training evaluates) or
with ``--stochastic`` sampled actions, on the run's scenario or a variant of it (``--env max_steps=500``),
and writes into ``--out`` (default ``RUN_DIR/evaluation``):

* ``metrics.json``: the mean return (its std over episodes), success, collisions and lambda, with what was
  evaluated (run, policy file, episodes, seed, mode, env changes);
* ``episodes.csv``: one row per episode;
* ``rollout.gif``: the first episode (``rollout.mp4`` too, when torchcodec can encode video);
* ``heatmap.png``: where the agents went over the episodes.

Training files are only read.
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import torch

__all__ = ["evaluate_run", "main"]


def _parse_env_overrides(pairs) -> dict:
    """``["max_steps=500", "num_envs=2"]`` -> ``{"max_steps": 500, ...}`` (values read as yaml scalars)."""
    from omegaconf import OmegaConf

    out = {}
    for pair in pairs or []:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise ValueError(f"--env {pair!r} is not allowed: give KEY=VALUE, e.g. --env max_steps=500")
        out[key.removeprefix("env.")] = OmegaConf.create({"v": value})["v"] if value != "" else None
    return out


def evaluate_run(run, out=None, episodes: int | None = None, seed: int | None = None,
                 stochastic: bool = False, env_overrides: dict | None = None, replica: int | None = None,
                 video: bool = True) -> dict:
    """Evaluate the policy of ``run`` (a run directory, ``policy.pt`` or ``checkpoint.pt``) and write the
    files of the module docstring into ``out``; returns ``metrics.json``'s content and ``out``.

    Raises ``FileNotFoundError`` or ``ValueError`` (naming the bad value) for a path that is not a run, an
    unknown env setting or a number of episodes below 1.
    """
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from ..analysis.plots import plot_heatmaps
    from .evaluation import evaluation_summary, heatmap_positions, write_rollout_gif
    from .builders import scenario_of
    from .policy import policy_source, load_policy, make_run_env, run_config

    run = Path(run)
    source = policy_source(run)
    cfg = run_config(source)
    episodes = cfg.train.eval_episodes if episodes is None else episodes
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes={episodes!r} is not allowed: give a positive number of episodes")
    seed = cfg.train.eval_seed if seed is None else int(seed)
    env_overrides = dict(env_overrides or {})
    env = make_run_env(source, num_envs=episodes, seed=seed, **env_overrides)
    policy = load_policy(source, replica=replica)
    scenario = scenario_of(env)
    out = Path(out) if out is not None else (run if run.is_dir() else run.parent) / "evaluation"
    out.mkdir(parents=True, exist_ok=True)
    env.set_seed(seed)
    mode = ExplorationType.RANDOM if stochastic else ExplorationType.DETERMINISTIC
    with torch.no_grad(), set_exploration_type(mode):
        if stochastic:
            torch.manual_seed(seed)  # the sampled actions, reproducibly
        data = env.rollout(scenario.max_steps, policy, break_when_any_done=False)
    summary, per_episode = evaluation_summary(data, scenario, {"episodes": 0, "env_steps": 0, "updates": 0})
    metrics = {"run": str(run), "policy": str(source), "scenario": scenario.name, "episodes": episodes,
               "seed": seed, "mode": "stochastic" if stochastic else "greedy",
               "max_steps": scenario.max_steps, "env_overrides": env_overrides,
               **{k: summary[k] for k in ("return", "return_std", "success", "collisions", "lambda")}}
    (out / "metrics.json").write_text(json.dumps(metrics, indent=1) + "\n")
    metrics["out"] = str(out)
    with (out / "episodes.csv").open("w", newline="") as f:
        columns = ("eval_episode", "return", "success", "collisions")
        writer = csv.DictWriter(f, columns, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(per_episode)
    if video:
        write_rollout_gif(scenario, data, out / "rollout.gif")
        _write_mp4_if_possible(scenario, data, out / "rollout.mp4")
    plot_heatmaps(scenario, [heatmap_positions(data, episodes)],
                  [f"{metrics['mode']} policy, {episodes} episodes"], out / "heatmap.png")
    return metrics


def _write_mp4_if_possible(scenario, data, path: Path) -> Path | None:
    """``rollout.mp4`` of the first episode where torchcodec's encoder is installed, else nothing."""
    try:
        from torchcodec.encoders import VideoEncoder
    except Exception:  # not installed, or installed without the FFmpeg libraries it loads at import
        return None
    from ..analysis.video import episode_frames
    from .evaluation import episode_track

    frames = episode_frames(scenario, *episode_track(data[0]))  # [T, H, W, 3] uint8
    VideoEncoder(torch.from_numpy(frames).permute(0, 3, 1, 2).contiguous(), frame_rate=20).to_file(str(path))
    return path


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(
        prog="damac-eval", description="Evaluate a trained damac-train run: metrics (JSON, CSV), a GIF of "
        "an episode and a heatmap.")
    parser.add_argument("run", metavar="RUN_DIR", help="a run directory of damac-train, or its policy.pt "
                        "or checkpoint.pt")
    parser.add_argument("--episodes", type=int, help="episodes, in parallel (default: the run's "
                        "train.eval_episodes)")
    parser.add_argument("--seed", type=int, help="the episodes' seed (default: the run's train.eval_seed)")
    parser.add_argument("--stochastic", action="store_true", help="sample the policy's actions instead of "
                        "taking the argmax")
    parser.add_argument("--env", nargs="+", metavar="KEY=VALUE", help="a variant of the run's scenario, "
                        "e.g. --env max_steps=500")
    parser.add_argument("--replica", type=int, help="for the checkpoint.pt of a run of train.num_seeds > 1: "
                        "which of its seeds (0..num_seeds-1)")
    parser.add_argument("--out", help="where the files go (default: RUN_DIR/evaluation)")
    parser.add_argument("--no-video", action="store_true", help="skip rollout.gif")
    args = parser.parse_args(argv)
    try:
        metrics = evaluate_run(args.run, args.out, args.episodes, args.seed, args.stochastic,
                               _parse_env_overrides(args.env), args.replica, video=not args.no_video)
    except (FileNotFoundError, ValueError) as error:
        print(f"damac-eval: {error}", file=sys.stderr)
        raise SystemExit(2) from None
    print(f"damac-eval: {metrics['mode']} policy of {metrics['policy']} on {metrics['scenario']}, "
          f"{metrics['episodes']} episodes from seed {metrics['seed']}: return {metrics['return']:.1f} "
          f"± {metrics['return_std']:.1f}, success {metrics['success']:.2f}, collisions "
          f"{metrics['collisions']:.1f}; files in {metrics['out']}")


if __name__ == "__main__":
    main()
