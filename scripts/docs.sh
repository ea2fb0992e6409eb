#!/usr/bin/env bash
# Build the documentation (docs/, Sphinx + MyST) into docs/_build/html, every warning an error.
# Needs the docs extra: pip install -e ".[docs]" (scripts/setup.sh installs it). Arguments go to Sphinx
# (scripts/docs.sh -E rebuilds every page).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -z "${VIRTUAL_ENV:-}" ] && [ -x "${VENV:-.venv}/bin/python" ]; then
  . "${VENV:-.venv}/bin/activate"
fi
python -m sphinx -W --keep-going -b html "$@" docs docs/_build/html
echo "docs: docs/_build/html/index.html"
