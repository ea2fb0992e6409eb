#!/usr/bin/env bash
# Create .venv (if missing) and install the package with its test extra.
# The pinned CPU torch wheel goes first so that the package's own range (torch>=2.1) installs nothing more.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV="${VENV:-.venv}"
if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV"
fi
. "$VENV/bin/activate"
python -m pip install -q --upgrade pip 2>/dev/null || true
python -m pip install -q "torch==${TORCH_VERSION:-2.13.0}"
python -m pip install -q -e ".[test]"
# marl-eval's data checker (tests/analysis/test_marl_eval.py): its own pins (pandas 1.4, jax, neptune) clash
# with ours and only its checker is needed, so it goes in without its dependencies (colorama is in [test])
python -m pip install -q --no-deps "id-marl-eval==0.0.4"
