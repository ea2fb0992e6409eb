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


def test_every_data_folder_is_listed():
    """setuptools ships data files by package: a folder of configs or maps missing from ``packages`` is
    left out of the wheel (and setuptools warns 'Package would be ignored' at every install)."""
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    roots = {ROOT / "conf": "torchrl_damac.conf", ROOT / "torchrl_damac": "torchrl_damac"}

    def package_of(path):
        root = next(r for r in roots if path.is_relative_to(r))
        return ".".join((roots[root], *path.parent.relative_to(root).parts))

    data = [*(ROOT / "conf").rglob("*.yaml"), *(ROOT / "torchrl_damac").rglob("*.txt")]
    assert len(data) > 10, data
    missing = {package_of(p) for p in data} - listed
    assert missing == set(), f"data folders missing from pyproject.toml's packages: {missing}"


def test_the_optional_extras_name_what_their_errors_say():
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    for extra in ("vmas", "tensorboard", "mlflow", "launchers", "docs", "test"):
        assert extra in extras, extra
