"""pyproject.toml ships every subpackage: a non-editable install (``pip install .``) copies only the
packages listed in ``[tool.setuptools] packages``."""
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_subpackage_is_listed():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "torchrl_damac").rglob("__init__.py")
             if "__pycache__" not in p.parts}
    assert found - listed == set(), f"subpackages missing from pyproject.toml's packages: {found - listed}"
    assert "torchrl_damac.conf" in listed  # conf/ ships inside the package (package-dir)


def test_the_optional_extras_name_what_their_errors_say():
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    for extra in ("vmas", "tensorboard", "mlflow", "launchers", "docs", "test"):
        assert extra in extras, extra
