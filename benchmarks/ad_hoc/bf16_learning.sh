#!/usr/bin/env bash
# What algo.precision=bf16 does to learning: the Quick start (method=damac_quick, Bottleneck, 1600
# episodes) at fp32 and at bf16 for each seed in SEEDS (default "0 1 2"). The two precisions of a seed
# run side by side, one torch thread each, so their wall times are comparable; seeds run in turn.
# On a CPU without bfloat16 GEMMs, bf16's GEMMs go through float32 with bfloat16's numbers
# (torchrl_damac/modules/bf16_gemm.py), so this measures bfloat16's arithmetic, not that CPU's speed.
# Results: $OUT/bottleneck-quick-<precision>_beta2.0_seed<s>/ (default OUT=benchmarks/results/bf16_learning).
# Restartable like the other sweeps (benchmarks/ad_hoc/run_or_resume.sh).
# The committed report ($OUT/report/) was made by benchmarks/learning_report.py, retired (benchmarks/ad_hoc/README.md).
# Tables from the runs now (the two precisions share a method label: give each its own OUT to compare them):
#   python -c "from torchrl_damac.analysis.runs import find_runs; from torchrl_damac.analysis.paper_tables import table1_markdown; print(table1_markdown(find_runs('$OUT'), '$OUT', {}, []))"
set -euo pipefail
cd "$(dirname "$0")/../.."
. benchmarks/ad_hoc/run_or_resume.sh
EPISODES="${EPISODES:-1600}"
OUT="${OUT:-benchmarks/results/bf16_learning}"
mkdir -p "$OUT"
for seed in ${SEEDS:-0 1 2}; do
  for precision in fp32 bf16; do
    run_or_resume "$OUT/bottleneck-quick-${precision}_beta2.0_seed${seed}" "$EPISODES" method=damac_quick algo.precision=$precision \
      seed=$seed train.threads=1 train.checkpoint_every=200 train.progress=false logger=none
  done
  wait
done
