#!/usr/bin/env bash
# The README's custom-map example: DAMAC (entropy bonus 0.01) on docs/maps/two_doors.txt, 2 agents,
# 100-step episodes, the quick preset's schedule for 1600 episodes. Writes benchmarks/results/custom_map/.
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT="${OUT:-benchmarks/results/custom_map}"
python -m torchrl_damac.train env=custom env.map_file=docs/maps/two_doors.txt 'env.routes=[[S,G]]' \
  env.n_agents=2 env.max_steps=100 algo.entropy_coeff=0.01 train.episodes=1600 train.eval_every=100 \
  train.checkpoint_buffer=false train.progress=false logger=none hydra.run.dir="$OUT" "$@"
