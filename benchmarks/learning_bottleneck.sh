#!/usr/bin/env bash
# DAMAC beta=1 against beta=0 on Bottleneck at the paper's hyperparameters (experiment=paper), 2 seeds,
# the four runs in parallel (one torch thread each). Results: benchmarks/results/learning/<run>/.
# Then: python benchmarks/learning_report.py benchmarks/results/learning
set -euo pipefail
cd "$(dirname "$0")/.."
EPISODES="${EPISODES:-6000}"
OUT=benchmarks/results/learning
mkdir -p "$OUT"
for seed in 0 1; do
  for beta in 1.0 0.0; do
    run="bottleneck_beta${beta}_seed${seed}"
    python -m torchrl_damac.train env=bottleneck experiment=paper algo.beta=$beta seed=$seed \
      train.episodes=$EPISODES train.checkpoint_every=1000 train.checkpoint_buffer=false \
      train.progress=false logger=none hydra.run.dir="$OUT/$run" > "$OUT/$run.log" 2>&1 &
  done
done
wait
