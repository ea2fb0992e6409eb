"""What ``train.log_video=true`` costs: one greedy evaluation of the Quick start's configuration
(``method=damac_quick``: 8 episodes of Bottleneck), with and without its first episode's video going to the
TorchRL ``CSVLogger`` (``.pt`` tensors), on one CPU thread; the two interleaved (``benchmarks/timing.py``).

    python -m benchmarks.eval_video_cost [--repeats 5]
"""
from __future__ import annotations

import argparse
import dataclasses
import tempfile
from pathlib import Path

import torch


def _trainer(root: Path, log_video: bool):
    from hydra import compose, initialize_config_module
    from torchrl.record.loggers import CSVLogger

    from torchrl_damac.train import Trainer
    from torchrl_damac.train.config import register_configs, to_run_config

    register_configs()
    with initialize_config_module(config_module="torchrl_damac.conf", version_base="1.3"):
        cfg = to_run_config(compose(config_name="config", overrides=["method=damac_quick"]))
    cfg = dataclasses.replace(cfg, train=dataclasses.replace(cfg.train, threads=1, log_video=log_video,
                                                             progress=False))
    run_dir = root / ("video" if log_video else "plain")
    return Trainer(cfg, run_dir, logger=CSVLogger(exp_name="bench", log_dir=str(run_dir / "torchrl_logs")))


def main(argv=None) -> None:
    from benchmarks.timing import Loop, interleaved

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        trainers = {"without video": _trainer(root, False), "with video": _trainer(root, True)}
        for trainer in trainers.values():  # warm-up (first rollout, lazy imports)
            trainer._record_evaluation()
        timings = interleaved({name: Loop(lambda count, t=t: [t._record_evaluation() for _ in range(count)])
                               for name, t in trainers.items()}, steps=1, repeats=args.repeats)
        videos = sorted((root / "video" / "torchrl_logs").rglob("*.pt"))
        size = videos[-1].stat().st_size / 2**20
        shape = tuple(torch.load(videos[-1]).shape)
    plain, video = timings["without video"].median, timings["with video"].median
    n = trainers["with video"].cfg.train.eval_episodes
    print(f"evaluation of method=damac_quick ({n} greedy episodes, 1 thread, median of {args.repeats}):"
          f" {plain:.2f} s without video, {video:.2f} s with "
          f"train.log_video=true: x{video / plain:.2f} (+{video - plain:.2f} s); video {list(shape)} uint8, "
          f"{size:.1f} MiB per evaluation as CSVLogger's .pt")


if __name__ == "__main__":
    main()
