#!/usr/bin/env bash
# Set everything up and run the Quick start: DAMAC on Bottleneck, method=damac_quick (conf/method/), which the
# app trains when its arguments choose no method=, algo=, experiment= or resume=.
# Arguments go to the app (scripts/run.sh seed=3 algo.beta=0; scripts/run.sh algo=maac trains MAAC instead).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
. "${VENV:-.venv}/bin/activate"
python -m torchrl_damac.train "$@"
