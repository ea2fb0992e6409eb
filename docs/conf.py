"""Sphinx configuration of the torchrl_damac documentation (``bash scripts/docs.sh`` builds it).

The API reference documents every module of the package: its pages use the ``damac-modules``
directive defined below, which finds the modules of a package at build time, so a new module appears
without editing a page, and a module that no page documents is a warning (an error under ``-W``).
"""
from __future__ import annotations

import importlib
import inspect
import os
import pkgutil
import sys

from docutils import nodes
from docutils.parsers.rst import directives
from docutils.statemachine import StringList
from sphinx.util import logging
from sphinx.util.docutils import SphinxDirective
from sphinx.util.nodes import nested_parse_with_titles

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, ROOT)  # the package of this checkout, installed or not

PACKAGE = "torchrl_damac"
#: modules that are not part of the API: the app's ``python -m`` entry and the packaged YAML configs
NOT_API = (f"{PACKAGE}.train.__main__", f"{PACKAGE}.conf")

project = "torchrl_damac"
author = "the torchrl_damac authors"
copyright = "2026, the torchrl_damac authors"
release = version = "0.1.0"

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
    "myst_parser",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "maps", "img", "Thumbs.db", ".DS_Store"]

# Markdown pages (MyST): $...$ maths, ::: fences, anchors on headings for links within and across pages
myst_enable_extensions = ["dollarmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

# autodoc: members in source order, types in the description; Google-style sections (Args:, Examples:)
autodoc_member_order = "bysource"
autodoc_typehints = "description"
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_ivar = True  # "Attributes:" as fields: a NamedTuple's fields are documented once, not twice

# intersphinx is deliberately not enabled: the build runs without network access, and its mappings are
# fetched at every build. References to torch and TorchRL objects stay plain text.

html_theme = "alabaster"
html_title = "torchrl_damac"
html_static_path: list[str] = []

logger = logging.getLogger(__name__)


def api_modules() -> list[str]:
    """Every module of the package that the API reference must document."""
    package = importlib.import_module(PACKAGE)
    names = [PACKAGE]
    for info in pkgutil.walk_packages(package.__path__, prefix=f"{PACKAGE}."):
        if not info.name.startswith(NOT_API):
            names.append(info.name)
    return sorted(names)


def reexports(name: str) -> list[str]:
    """The classes and functions that module ``name`` lists but imports from elsewhere: they are
    documented where they are defined, once (twice would make every reference to them ambiguous)."""
    module = importlib.import_module(name)
    public = getattr(module, "__all__", [n for n in vars(module) if not n.startswith("_")])

    def defined_elsewhere(obj) -> bool:
        return (inspect.isclass(obj) or inspect.isfunction(obj)) and getattr(obj, "__module__", name) != name

    return sorted(n for n in public if defined_elsewhere(getattr(module, n, None)))


class DamacModules(SphinxDirective):
    """``.. damac-modules:: PACKAGE``: one section with ``automodule`` (members included, re-exports left
    out) per module of ``PACKAGE``, subpackages' modules included; ``:flat:`` takes only its direct
    non-package modules."""

    required_arguments = 1
    option_spec = {"flat": directives.flag}

    def run(self):
        self.env.note_reread()  # the package's modules are found at build time: read this page every build
        root = self.arguments[0]
        names = [name for name in api_modules() if name.startswith(f"{root}.")]
        if "flat" in self.options:
            names = [name for name in names if "." not in name[len(root) + 1:]
                     and not hasattr(importlib.import_module(name), "__path__")]
        lines = []
        for name in names:
            title = f"``{name}``"
            lines += [title, "-" * len(title), "", f".. automodule:: {name}", "   :members:",
                      "   :show-inheritance:"]
            reexported = reexports(name)
            if reexported:
                lines.append(f"   :exclude-members: {', '.join(reexported)}")
            lines.append("")
        container = nodes.Element()
        nested_parse_with_titles(self.state, StringList(lines, source=f"damac-modules {root}"), container)
        return container.children


def check_every_module_documented(app, env):
    """A warning (so, under ``-W``, a failed build) for every module of the package no page documents."""
    documented = set(env.domaindata.get("py", {}).get("modules", {}))
    for name in api_modules():
        if name not in documented:
            logger.warning("module %s is not in the API reference (docs/api/)", name)


def setup(app):
    app.add_directive("damac-modules", DamacModules)
    app.connect("env-check-consistency", check_every_module_documented)
    return {"parallel_read_safe": True}
