#!/usr/bin/env bash
# DAMAC beta=1 against beta=0 on Bottleneck at the paper's hyperparameters (experiment=paper), for each
# seed in SEEDS (default "0 1") and beta in BETAS (default "1.0 0.0"), all runs in parallel (one torch
# thread each).
# EXTRA: more Hydra overrides for every run; TAG: a label appended to the scenario in the run names
# (e.g. TAG=-normrew EXTRA="algo.normalise_rewards=true"); ENV: the scenario (default bottleneck).
# Results: $OUT/<run>/ (default OUT=benchmarks/results/learning).
# Restartable: a run whose train.csv holds EPISODES episodes is skipped, one with a checkpoint resumes
# from it exactly (the checkpoint holds the replay buffer), so a sweep can span sittings.
# The committed summaries ($OUT/summary.md, curves.png, train_curves.png) were made by
# benchmarks/learning_report.py, retired (benchmarks/ad_hoc/README.md). Tables from the runs now (runs that
# differ only by TAG/EXTRA share a method label: give each its own OUT):
#   python -c "from torchrl_damac.analysis.runs import find_runs; from torchrl_damac.analysis.paper_tables import table1_markdown; print(table1_markdown(find_runs('$OUT'), '$OUT', {}, []))"
set -euo pipefail
cd "$(dirname "$0")/../.."
. benchmarks/ad_hoc/run_or_resume.sh
EPISODES="${EPISODES:-6000}"
SEEDS="${SEEDS:-0 1}"
OUT="${OUT:-benchmarks/results/learning}"
EXTRA="${EXTRA:-}"
TAG="${TAG:-}"
ENV="${ENV:-bottleneck}"
mkdir -p "$OUT"
for seed in $SEEDS; do
  for beta in ${BETAS:-1.0 0.0}; do
    run_or_resume "$OUT/${ENV}${TAG}_beta${beta}_seed${seed}" "$EPISODES" env=$ENV experiment=paper algo.beta=$beta \
      seed=$seed train.checkpoint_every=250 train.progress=false logger=none $EXTRA
  done
done
wait
