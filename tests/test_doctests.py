"""Every ``>>>`` example in the package's docstrings runs and prints what it says.

Each module of :mod:`torchrl_damac` is imported with :mod:`importlib`, its doctests are collected with
:class:`doctest.DocTestFinder` and run with a :class:`doctest.DocTestRunner`; one test per module that has
examples, failing with the doctest report of every example that went wrong.
"""
from __future__ import annotations

import doctest
import importlib
import io
import pkgutil

import pytest

import torchrl_damac

FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def module_names() -> list[str]:
    """Every module of the package, subpackages included (``conf`` holds YAML files only)."""
    names = [torchrl_damac.__name__]
    for info in pkgutil.walk_packages(torchrl_damac.__path__, prefix=f"{torchrl_damac.__name__}."):
        if info.name.split(".")[-1] == "__main__" or info.name.startswith(f"{torchrl_damac.__name__}.conf"):
            continue  # __main__ runs the app when imported
        names.append(info.name)
    return sorted(names)


def doctests_of(name: str) -> list[doctest.DocTest]:
    module = importlib.import_module(name)
    finder = doctest.DocTestFinder(exclude_empty=True)
    return [test for test in finder.find(module, name) if test.examples]


MODULES = module_names()
WITH_EXAMPLES = [name for name in MODULES if doctests_of(name)]


def test_the_package_has_doctests():
    # the modules whose examples the README and the API reference point at
    for name in ("torchrl_damac.domain.transforms", "torchrl_damac.envs.pettingzoo",
                 "torchrl_damac.modules.attention_critic", "torchrl_damac.objectives.damac"):
        assert name in WITH_EXAMPLES, name


def run_doctests(name: str) -> tuple[doctest.TestResults, str]:
    """Run every doctest of module ``name``; the results and the runner's report of the failures."""
    report = io.StringIO()
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    failed = attempted = 0
    for test in doctests_of(name):
        result = runner.run(test, out=report.write)
        failed, attempted = failed + result.failed, attempted + result.attempted
    return doctest.TestResults(failed, attempted), report.getvalue()


@pytest.mark.parametrize("name", WITH_EXAMPLES)
def test_module_doctests(name):
    results, report = run_doctests(name)
    assert results.attempted > 0, f"{name}: no example ran"
    if results.failed:
        pytest.fail(f"{name}: {results.failed} of {results.attempted} examples failed\n{report}",
                    pytrace=False)
