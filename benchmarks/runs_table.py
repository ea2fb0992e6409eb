"""A markdown table of kept runs, one row per group of seeds: greedy evaluation at the end and over training.

    python benchmarks/runs_table.py benchmarks/results/decisive [--by-updates]

Every directory under the given roots that holds ``eval.csv`` and ``finished.json`` is a run; runs are grouped
by their parent directory's path below the root (``<group>/seed<k>``). Per group:

* ``final success`` / ``final return``: the greedy evaluation at the last episode (8 episodes by default),
  mean over seeds, with each seed's value;
* ``best return``: the highest 3-evaluation trailing mean of the greedy return, mean over seeds;
* ``success >= 0.5 at``: the first evaluation episode with greedy success >= 0.5, per seed, ``-`` where a seed
  never got there within the budget (censored, not dropped);
* ``updates``: gradient steps per seed at the end (so runs can be compared at equal updates too);
* with ``--by-updates``, ``return at U``: each seed's greedy return at the last evaluation with at most U
  updates, for the smallest final update count of all groups (equal updates across groups).
"""
from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np

from torchrl_damac.analysis.metrics import moving_average


def read_eval(path: Path) -> dict[str, np.ndarray]:
    with path.open() as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def groups(roots) -> dict[str, list[Path]]:
    found: dict[str, list[Path]] = {}
    for root in map(Path, roots):
        for marker in sorted(root.rglob("finished.json")):
            run = marker.parent
            if not (run / "eval.csv").exists() or not run.name.startswith("seed"):
                continue
            found.setdefault(str(run.parent.relative_to(root)), []).append(run)
    return found


def _fmt(values, digits=2) -> str:
    return "/".join("-" if v is None else f"{v:.{digits}f}" for v in values)


def table(roots, by_updates: bool = False) -> str:
    found = groups(roots)
    if not found:
        raise SystemExit(f"runs_table: no finished runs under {', '.join(map(str, roots))}")
    evals = {g: [read_eval(r / "eval.csv") for r in runs] for g, runs in found.items()}
    equal_updates = min(int(e["updates"][-1]) for es in evals.values() for e in es)
    header = ["group", "seeds", "episodes", "updates", "final success", "final return", "best return",
              "success >= 0.5 at"]
    if by_updates:
        header.append(f"return at {equal_updates} updates")
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for g, es in evals.items():
        finals_s = [e["success"][-1] for e in es]
        finals_r = [e["return"][-1] for e in es]
        best = [moving_average(e["return"], 3).max() for e in es]
        reached = []
        for e in es:
            hit = np.nonzero(e["success"] >= 0.5)[0]
            reached.append(float(e["episode"][hit[0]]) if len(hit) else None)
        row = [g, str(len(es)), f"{int(es[0]['episode'][-1])}", _fmt([e["updates"][-1] for e in es], 0),
               f"{np.mean(finals_s):.2f} ({_fmt(finals_s)})",
               f"{np.mean(finals_r):.0f} ({_fmt(finals_r, 0)})",
               f"{np.mean(best):.0f} ({_fmt(best, 0)})", _fmt(reached, 0)]
        if by_updates:
            at = [e["return"][np.nonzero(e["updates"] <= equal_updates)[0][-1]] for e in es]
            row.append(f"{np.mean(at):.0f} ({_fmt(at, 0)})")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("roots", nargs="+", type=Path)
    parser.add_argument("--by-updates", action="store_true", help="add each group's return at equal updates")
    args = parser.parse_args(argv)
    print(table(args.roots, args.by_updates))
    for runs in groups(args.roots).values():
        json.loads((runs[0] / "finished.json").read_text())  # a kept run's marker must parse


if __name__ == "__main__":
    main()
