#!/usr/bin/env bash
# Create the venv ($VENV, default .venv; made if missing) and install the package with its test extra (and its
# docs extra, once pyproject.toml has one). The pinned CPU torch wheel goes first so that the package's own range
# (torch>=2.1) installs nothing more.
# The installs run only when the venv is missing or stale: $VENV/.setup-stamp holds a hash of pyproject.toml,
# setup.cfg, this script and TORCH_VERSION, written after a set-up that succeeded; when it matches, nothing is
# installed. SETUP_FORCE=1 (or deleting the stamp) installs again.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV="${VENV:-.venv}"
TORCH_VERSION="${TORCH_VERSION:-2.13.0}"
STAMP="$VENV/.setup-stamp"
want="$({ cat pyproject.toml setup.cfg scripts/setup.sh; echo "torch==$TORCH_VERSION"; } | sha256sum | cut -d' ' -f1)"
if [ -z "${SETUP_FORCE:-}" ] && [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$want" ] \
   && "$VENV/bin/python" -c "" 2>/dev/null; then
  echo "setup: $VENV is up to date with pyproject.toml, setup.cfg and scripts/setup.sh; nothing to install"
  exit 0
fi
if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV"
fi
rm -f "$STAMP"  # a set-up that fails half-way leaves no stamp, so the next one runs in full
. "$VENV/bin/activate"
python -m pip install -q --upgrade pip 2>/dev/null || true
python -m pip install -q "torch==$TORCH_VERSION"
extras="test"
if grep -Eq '^docs[[:space:]]*=' pyproject.toml; then  # the docs extra (scripts/docs.sh), where there is one
  extras="test,docs"
fi
python -m pip install -q -e ".[$extras]"
# marl-eval's data checker (tests/analysis/test_marl_eval.py): its own pins (pandas 1.4, jax, neptune) clash
# with ours and only its checker is needed, so it goes in without its dependencies (colorama is in [test])
python -m pip install -q --no-deps "id-marl-eval==0.0.4"
echo "$want" > "$STAMP"
