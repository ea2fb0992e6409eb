#!/usr/bin/env bash
# The first comparison (issue: baselines): every algorithm at beta = 0 and beta = 1 on Bottleneck, at
# the paper's schedule (experiment=paper: 8 rollouts; off-policy: buffer 1e6, batch 1024, 4 updates per
# 100 env steps), EPISODES episodes (default 1000), seeds SEEDS (default "0 1"), evaluated greedily
# every 50 episodes on the same 8 fixed seeds. All runs in parallel, one torch thread each.
# ALGOS (default "damac maac maddpg coma mappo"); EXTRA_<algo>: more overrides for one algorithm
# (default for damac: algo.entropy_coeff=0.01, the setting of benchmarks/results/learning_algorithm1).
# Results: $OUT/<algo>_beta<b>_seed<s>/ (default OUT=benchmarks/results/comparison).
# Restartable: a finished run is skipped, an unfinished one resumes exactly from its checkpoint.
# The committed summary ($OUT/summary.md, curves.png, train_curves.png, heatmaps_by_algorithm.png) was made by
# benchmarks/comparison_report.py, retired (benchmarks/ad_hoc/README.md). Tables from the runs now:
#   python -c "from torchrl_damac.analysis.runs import find_runs; from torchrl_damac.analysis.paper_tables import table1_markdown; print(table1_markdown(find_runs('$OUT'), '$OUT', {}, []))"
set -euo pipefail
cd "$(dirname "$0")/../.."
. benchmarks/ad_hoc/run_or_resume.sh
EPISODES="${EPISODES:-1000}"
SEEDS="${SEEDS:-0 1}"
OUT="${OUT:-benchmarks/results/comparison}"
ALGOS="${ALGOS:-damac maac maddpg coma mappo}"
EXTRA_damac="${EXTRA_damac:-algo.entropy_coeff=0.01}"
mkdir -p "$OUT"
for algo in $ALGOS; do
  extra_var="EXTRA_${algo}"
  extra="${!extra_var:-}"
  for seed in $SEEDS; do
    for beta in ${BETAS:-0.0 1.0}; do
      run_or_resume "$OUT/${algo}_beta${beta}_seed${seed}" "$EPISODES" env=bottleneck experiment=paper algo=$algo \
        algo.beta=$beta seed=$seed train.eval_every=50 train.checkpoint_every=250 train.progress=false logger=none $extra
    done
  done
done
wait
