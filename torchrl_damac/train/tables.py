"""The run's tables: append-only metric CSV files, and rewinding a TorchRL logger on resume.

A resumed run continues from its last checkpoint, so whatever was logged between that checkpoint
and a crash is logged again. ``CsvTable.truncate_after`` and :func:`rewind_logger` drop or skip those
rows so that every table and logger holds each episode once.
"""
from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

__all__ = ["CsvTable", "clear_logger_files", "rewind_logger"]


class CsvTable:
    """Append-only CSV with a header; ``truncate_after(episode)`` drops rows a resumed run will redo."""

    def __init__(self, path: Path, columns):
        self.path, self.columns = Path(path), tuple(columns)
        if not self.path.exists():
            with self.path.open("w", newline="") as f:
                csv.writer(f).writerow(self.columns)

    def append(self, row: dict) -> None:
        with self.path.open("a", newline="") as f:
            csv.writer(f).writerow([_fmt(row.get(c, "")) for c in self.columns])

    def read(self) -> dict[str, np.ndarray]:
        with self.path.open() as f:
            rows = list(csv.DictReader(f))
        return {c: np.array([float(r[c]) if r[c] != "" else np.nan for r in rows]) for c in self.columns}

    def truncate_after(self, episode: int) -> None:
        with self.path.open() as f:
            rows = list(csv.reader(f))
        keep = [rows[0]] + [r for r in rows[1:] if int(float(r[0])) <= episode]
        tmp = self.path.with_suffix(".tmp")
        with tmp.open("w", newline="") as f:
            csv.writer(f).writerows(keep)
        os.replace(tmp, self.path)

    @staticmethod
    def clear(path: Path) -> None:
        """Keep only the header of the CSV file at ``path`` (a run that starts again from scratch)."""
        path = Path(path)
        with path.open() as f:
            header = f.readline()
        tmp = path.with_suffix(".tmp")
        tmp.write_text(header)
        os.replace(tmp, path)

    def last_episode(self) -> int:
        """The largest episode a row holds (0 for a table without rows)."""
        with self.path.open() as f:
            episodes = [int(float(r[0])) for r in list(csv.reader(f))[1:] if r]
        return max(episodes, default=0)


def _fmt(value):
    if isinstance(value, float):
        return repr(value)
    return value


def rewind_logger(logger, episode: int, logged_through: int) -> int:
    """Make a TorchRL logger continue after ``episode`` (the checkpoint) without duplicated steps.

    A :class:`~torchrl.record.loggers.CSVLogger`'s scalar files (``step,value`` lines) are truncated
    to steps ``<= episode``, so the resumed run writes the rest once. Loggers whose history cannot be
    rewritten (wandb, which resumes the same run id) get nothing they already hold: the returned
    step is the last one to skip, ``logged_through`` (the last episode the metric tables reached
    before the crash; an exact resume logs the same values again).

    Returns:
        The last step not to send to ``logger`` again (``episode`` for a CSVLogger).
    """
    from torchrl.record.loggers import CSVLogger

    if logger is None:
        return episode
    if isinstance(logger, CSVLogger):
        scalars = Path(logger.experiment.log_dir) / "scalars"
        for path in scalars.rglob("*.csv") if scalars.exists() else ():
            lines = path.read_text().splitlines()
            keep = [line for line in lines if line and int(float(line.split(",", 1)[0])) <= episode]
            tmp = path.with_suffix(".tmp")
            tmp.write_text("".join(line + "\n" for line in keep))
            os.replace(tmp, path)
        return episode
    return max(episode, logged_through)


def clear_logger_files(run_dir) -> None:
    """A run that starts again from scratch in ``run_dir`` (killed before its first checkpoint): empty the
    TorchRL CSVLogger's scalar files under ``run_dir/torchrl_logs`` (the fresh run logs every step again,
    so none is held twice) and forget the wandb run id (a new wandb run, which takes steps from 0 again)."""
    logs = Path(run_dir) / "torchrl_logs"
    for path in sorted(logs.rglob("*.csv")) if logs.is_dir() else ():
        if "scalars" in path.relative_to(logs).parts:
            path.write_text("")
    (Path(run_dir) / "wandb_id.txt").unlink(missing_ok=True)
