#!/usr/bin/env bash
# Set everything up (scripts/setup.sh: skipped while the venv is up to date) and run the test suite.
#   scripts/test.sh                 # the fast tier: every test not marked slow (-m "not slow")
#   scripts/test.sh --all           # every test, the slow ones too (what .ci/run runs)
# Other arguments go to pytest (scripts/test.sh --all tests/train -x); an -m of your own replaces the tier's.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
. "${VENV:-.venv}/bin/activate"
tier=(-m "not slow")
args=()
for arg in "$@"; do
  if [ "$arg" = "--all" ]; then tier=(); else args+=("$arg"); fi
done
if [ ${#tier[@]} -gt 0 ]; then
  echo "test: the fast tier (not marked slow); scripts/test.sh --all runs every test"
fi
# one worker per core (pytest-xdist): the tests run one torch thread each (tests/conftest.py), so two
# workers on the 2-core CI machine use both cores; TEST_WORKERS=0 runs them in this process
python -m pytest -n "${TEST_WORKERS:-auto}" ${tier[@]+"${tier[@]}"} ${args[@]+"${args[@]}"}
