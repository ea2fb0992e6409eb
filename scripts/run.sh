#!/usr/bin/env bash
# Set everything up and run the Quick start: DAMAC on Bottleneck, method=damac_quick (conf/method/).
# Arguments go to the app (scripts/run.sh seed=3 algo.beta=0); one naming method= or algo= replaces the
# Quick start's method (scripts/run.sh algo=maac).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
. "${VENV:-.venv}/bin/activate"
method=(method=damac_quick)
for arg in "$@"; do
  case "$arg" in method=*|algo=*|+method=*|resume=*) method=() ;; esac
done
python -m torchrl_damac.train "${method[@]}" "$@"
