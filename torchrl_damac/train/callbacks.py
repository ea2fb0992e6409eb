"""Trainer callbacks: code of your own at fixed points of :meth:`Trainer.train
<torchrl_damac.train.loop.Trainer.train>`, and metrics of your own in its tables.

Subclass :class:`Callback` and override the hooks you need; pass instances as ``Trainer(...,
callbacks=[...])``, or name classes (instantiated with no arguments) as
``train.callbacks=[my_pkg.MyCallback]`` from the app. The hooks, in the order one batch fires them:

* :meth:`Callback.on_batch_collected` ``(trainer, batch)``: a collected batch ``[R*E, T]`` (replica-major
  for ``train.num_seeds=R``: ``trainer.layout.parts(batch)`` splits it), before the updates it brings;
* :meth:`Callback.on_update` ``(trainer, metrics)``: after that batch's updates, ``metrics`` the list of the
  algorithm's outputs, one per update (fired only for a batch that made updates);
* :meth:`Callback.on_evaluation_end` ``(trainer, metrics)``: after each greedy evaluation, ``metrics`` its
  eval.csv row (replica 0's; before the row is written);
* :meth:`Callback.on_train_end` ``(trainer, result)``: once, after the end-of-run files, with what
  :meth:`~torchrl_damac.train.loop.Trainer.train` returns.

**Metrics of your own.** A hook that returns a dict of scalars (or calls ``trainer.log_extra({...})``) adds
them to the row being logged: ``on_evaluation_end``'s to that evaluation's eval.csv row, the others' to the
train.csv rows of the next episodes that end (the latest value of each key). They reach the TorchRL logger
with the rest of the row (``train/<key>``, ``eval/<key>``), and the table gains a column (earlier rows keep
it empty). With several seeds side by side a value goes to every seed's row, or a list of R values one to
each.
"""
from __future__ import annotations

import csv
import importlib
import os

__all__ = ["Callback", "add_columns", "adopt_header", "build_callbacks", "resolve_callback"]


class Callback:
    """A Trainer callback: every hook does nothing unless overridden; a hook may return a dict of scalars
    for the row being logged (see the module's docstring)."""

    def on_batch_collected(self, trainer, batch):
        return None

    def on_update(self, trainer, metrics: list):
        return None

    def on_evaluation_end(self, trainer, metrics: dict):
        return None

    def on_train_end(self, trainer, result: dict):
        return None


def resolve_callback(path: str):
    """The class at the dotted path ``pkg.module.Name`` (or ``pkg.module:Name``), or ``ValueError`` in one
    line naming the path and what is wrong."""
    module_name, sep, attr = path.partition(":") if ":" in path else path.rpartition(".")
    where = f"config train.callbacks entry {path!r}"
    if not sep or not module_name or not attr:
        raise ValueError(f"{where} is not allowed: give a dotted path to a class, e.g. my_pkg.MyCallback")
    try:
        module = importlib.import_module(module_name)
    except ImportError as err:
        raise ValueError(f"{where}: module {module_name!r} cannot be imported ({err})") from None
    if not hasattr(module, attr):
        raise ValueError(f"{where}: module {module_name!r} has no {attr!r}")
    cls = getattr(module, attr)
    if not callable(cls):
        raise ValueError(f"{where}: {attr!r} is not a class (a {type(cls).__name__})")
    return cls


def build_callbacks(paths) -> list:
    """Instances of the classes the dotted ``paths`` name, each built with no arguments."""
    out = []
    for path in paths:
        cls = resolve_callback(path)
        try:
            out.append(cls())
        except TypeError as err:
            raise ValueError(f"config train.callbacks entry {path!r}: {cls.__name__}() cannot be built with "
                             f"no arguments ({err})") from None
    return out


def adopt_header(table) -> None:
    """Give a :class:`~torchrl_damac.train.tables.CsvTable` the columns its file's header has beyond its own
    (a resumed run whose callbacks added columns): its rows then keep them."""
    with table.path.open() as f:
        header = tuple(next(csv.reader(f), ()))
    if len(header) > len(table.columns) and header[: len(table.columns)] == table.columns:
        table.columns = header


def add_columns(table, names) -> None:
    """Widen ``table`` (and its file) by the ``names`` it lacks; earlier rows get empty cells."""
    new = tuple(n for n in names if n not in table.columns)
    if not new:
        return
    table.columns = (*table.columns, *new)
    with table.path.open() as f:
        rows = list(csv.reader(f))[1:]
    tmp = table.path.with_suffix(".tmp")
    with tmp.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(table.columns)
        writer.writerows(row + [""] * (len(table.columns) - len(row)) for row in rows)
    os.replace(tmp, table.path)


def _scalar(value):
    """A callback's value as a Python number where it is one (a 0-d tensor, a numpy scalar)."""
    import numpy as np
    import torch

    if torch.is_tensor(value) or isinstance(value, np.generic):
        return value.item()
    return value


class CallbackHub:
    """The Trainer's callbacks and the scalars they add to the rows being logged.

    ``phase`` is ``"eval"`` while ``on_evaluation_end`` runs (its scalars join that evaluation's eval.csv
    row) and ``"train"`` otherwise (they join the train.csv rows of the next episodes that end).
    """

    def __init__(self, callbacks):
        self.callbacks = list(callbacks)
        self.extras: dict[str, dict] = {"train": {}, "eval": {}}
        self.phase = "train"

    def log_extra(self, values: dict) -> None:
        self.extras[self.phase].update(values)

    def fire(self, trainer, hook: str, *args, phase: str = "train") -> None:
        """Call ``hook(trainer, *args)`` of every callback; a returned dict is logged as :meth:`log_extra`."""
        self.phase = phase
        try:
            for callback in self.callbacks:
                out = getattr(callback, hook)(trainer, *args)
                if out:
                    self.log_extra(out)
        finally:
            self.phase = "train"

    def with_extras(self, row: dict, phase: str, replica: int) -> dict:
        """``row`` with the scalars callbacks added for ``phase`` (replica ``replica``'s where a list)."""
        extras = self.extras[phase]
        if not extras:
            return row
        per_replica = {k: v[replica] if isinstance(v, (list, tuple)) else v for k, v in extras.items()}
        return {**row, **{k: _scalar(v) for k, v in per_replica.items()}}

    def append(self, table, row: dict, phase: str) -> None:
        """Append ``row`` to ``table``, first widening it by the columns callbacks added."""
        add_columns(table, self.extras[phase])
        table.append(row)

    def clear(self, phase: str) -> None:
        self.extras[phase] = {}

