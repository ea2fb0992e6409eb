""":mod:`benchmarks.maac_reference_harness` imports MAAC's top-level ``utils`` and ``algorithms`` (directories
without ``__init__.py``, whose modules import each other by those names) from the checkout it is given,
leaving the interpreter's search path alone, and puts back whatever the caller had under those names."""
import sys
import types

from benchmarks import maac_reference_harness as harness


def _fake_checkout(root):
    (root / "algorithms").mkdir(parents=True)
    (root / "utils").mkdir()
    (root / "utils" / "misc.py").write_text("WHERE = 'checkout'\n")
    (root / "utils" / "buffer.py").write_text("class ReplayBuffer:\n    pass\n")
    (root / "algorithms" / "attention_sac.py").write_text(
        "from utils.misc import WHERE\n\nclass AttentionSAC:\n    where = WHERE\n")


def test_loads_the_checkouts_packages_and_restores_the_callers(tmp_path, monkeypatch):
    _fake_checkout(tmp_path / "MAAC")
    theirs = types.ModuleType("utils")
    monkeypatch.setitem(sys.modules, "utils", theirs)
    monkeypatch.setattr(harness, "MAAC_DIR", str(tmp_path / "MAAC"))
    monkeypatch.setattr(harness, "_maac", None)
    sac, buffer = harness._load_maac()
    assert sac.where == "checkout" and buffer.__name__ == "ReplayBuffer"
    assert sys.modules["utils"] is theirs and "algorithms" not in sys.modules
