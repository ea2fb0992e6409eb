"""``import benchmarks`` is the repository's ``benchmarks/`` package here, however pytest was started.

``python -m pytest`` (scripts/test.sh) puts the repository root on the import path, and the package is found
there; the ``pytest`` command does not, and ``tests/benchmarks/`` (a directory without ``__init__.py`` on
pytest's path) would then be taken for it. Registering the package by its file first settles it either way.
"""
import importlib.util
import sys
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parents[2] / "benchmarks"

if getattr(sys.modules.get("benchmarks"), "__file__", None) != str(_PACKAGE / "__init__.py"):
    _spec = importlib.util.spec_from_file_location("benchmarks", _PACKAGE / "__init__.py",
                                                   submodule_search_locations=[str(_PACKAGE)])
    _module = importlib.util.module_from_spec(_spec)
    sys.modules["benchmarks"] = _module
    _spec.loader.exec_module(_module)
