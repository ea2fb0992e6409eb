"""Copy the files that recompute the tables from finished runs into the repository.

    python benchmarks/keep_runs.py SWEEP_DIR DEST_DIR

For every run directory under ``SWEEP_DIR`` that holds ``finished.json`` (a run that trained all its
episodes), copy ``finished.json``, ``eval.csv``, ``config.yaml`` and ``train.csv`` compressed as
``train.csv.gz`` to the same relative path under ``DEST_DIR``; nothing else (no ``.hydra/``, logs,
checkpoints, trajectories or figures). A run already kept with the same ``finished.json`` is left as it
is; the lines of ``commands.txt`` (the sweep's exact commands, as ``benchmarks/decisive_experiments.sh``
writes it) that ``DEST_DIR/commands.txt`` lacks are appended to it (an earlier sweep's commands there stay).
"""
from __future__ import annotations

import argparse
import gzip
import shutil
from pathlib import Path

KEPT = ("finished.json", "eval.csv", "config.yaml")


def keep_runs(source: Path, dest: Path) -> list[Path]:
    """Copy every finished run under ``source`` to ``dest``; returns the run directories copied now."""
    copied = []
    for marker in sorted(source.rglob("finished.json")):
        run = marker.parent
        target = dest / run.relative_to(source)
        if ((target / "finished.json").exists()
                and (target / "finished.json").read_bytes() == marker.read_bytes()):
            continue
        target.mkdir(parents=True, exist_ok=True)
        for name in KEPT:
            if (run / name).exists():
                shutil.copyfile(run / name, target / name)
        if (run / "train.csv").exists():
            with (run / "train.csv").open("rb") as f, \
                    gzip.GzipFile(target / "train.csv.gz", "wb", mtime=0) as g:
                shutil.copyfileobj(f, g)
        copied.append(target)
    if (source / "commands.txt").exists():
        dest.mkdir(parents=True, exist_ok=True)
        log = dest / "commands.txt"
        text = log.read_text() if log.exists() else ""
        kept = set(text.splitlines())
        new = [line for line in (source / "commands.txt").read_text().splitlines() if line not in kept]
        if new:
            # a kept file edited by hand may lack its final newline: the first new line must not join its last
            joint = "\n" if text and not text.endswith("\n") else ""
            with log.open("a") as f:
                f.write(joint + "".join(f"{line}\n" for line in new))
    return copied


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("source", type=Path, help="a sweep directory (hydra.sweep.dir)")
    parser.add_argument("dest", type=Path, help="where the kept files go, e.g. benchmarks/results/decisive")
    args = parser.parse_args(argv)
    if not args.source.is_dir():
        raise SystemExit(f"keep_runs: {args.source} is not a directory")
    for target in keep_runs(args.source, args.dest):
        print(f"kept {target}")


if __name__ == "__main__":
    main()
