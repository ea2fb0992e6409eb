"""Every Python block of README.md, and of the user guide's pages, runs as written (from the repository root).

A block meant to be read, not run, is fenced as ```text or ```pycon instead of ```python. A block that
trains (it builds a TorchRL ``Collector``) takes several seconds and is marked slow. The guide's
custom-maps page (docs/guide/maps.md) is its author's and is not collected here.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FENCE = re.compile(r"```python\n(.*?)```", flags=re.S)
NOT_COLLECTED = {"maps.md"}


def python_blocks(path: Path) -> list[str]:
    return FENCE.findall(path.read_text())


README = python_blocks(ROOT / "README.md")
GUIDE = [(f"{page.relative_to(ROOT)}#{k}", block)
         for page in sorted((ROOT / "docs" / "guide").glob("*.md")) if page.name not in NOT_COLLECTED
         for k, block in enumerate(python_blocks(page))]


def params(blocks: list[tuple[str, str]]) -> list:
    return [pytest.param(source, id=name, marks=[pytest.mark.slow] if "Collector(" in source else [])
            for name, source in blocks]


def test_the_readme_has_python_blocks():
    assert len(README) >= 2


def run_block(source: str, name: str, monkeypatch) -> None:
    monkeypatch.chdir(ROOT)
    exec(compile(source, name, "exec"), {"__name__": "__readme__"})


@pytest.mark.parametrize("source", params([(f"README.md#{k}", block) for k, block in enumerate(README)]))
def test_readme_block_runs(source, request, monkeypatch):
    run_block(source, request.node.callspec.id, monkeypatch)


@pytest.mark.parametrize("source", params(GUIDE))
def test_guide_block_runs(source, request, monkeypatch):
    run_block(source, request.node.callspec.id, monkeypatch)
