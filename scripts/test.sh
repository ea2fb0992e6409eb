#!/usr/bin/env bash
# Set everything up and run the test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
. "${VENV:-.venv}/bin/activate"
# one worker per core (pytest-xdist): the tests run one torch thread each (tests/conftest.py), so two
# workers on the 2-core CI machine use both cores; TEST_WORKERS=0 runs them in this process
python -m pytest -n "${TEST_WORKERS:-auto}" "$@"
