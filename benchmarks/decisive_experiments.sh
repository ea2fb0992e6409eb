#!/usr/bin/env bash
# What limits the off-policy family's learning on Bottleneck: small decisive experiments, seeds 0-2 side by
# side (train.num_seeds=3), greedy evaluation every 40 episodes, the paper's schedule (experiment=paper)
# unless an experiment changes one setting of it.
#
#   bash benchmarks/decisive_experiments.sh OUT [EXPERIMENT ...]
#
# Run it from a checkout of a fixed commit (a separate `git worktree`, with its own .venv), so that edits made
# while it runs do not mix in. Every experiment is a Hydra multirun with resume=auto into OUT/<experiment>/:
# running the same command again skips finished runs and resumes unfinished ones from their checkpoints.
# With no EXPERIMENT every one runs, in the order below. Then: python benchmarks/runs_table.py OUT --by-updates
# (the table) and python benchmarks/keep_runs.py OUT benchmarks/results/decisive (the files worth committing).
set -euo pipefail
out="${1:?usage: decisive_experiments.sh OUT [EXPERIMENT ...]}"
shift
common=(env=bottleneck experiment=paper seed=0 train.num_seeds=3 train.eval_every=40 train.checkpoint_every=100
        train.figures=none train.progress=false train.threads=1 logger=none resume=auto)

declare -A experiments=(
  # tau for DAMAC with the entropy bonus, MAAC's reference tau 0.001 (the paper's) against 0.005 and 0.01
  [damac_ent_tau0.001]="method=damac_ent algo.tau=0.001 train.episodes=1000"
  [damac_ent_tau0.005]="method=damac_ent algo.tau=0.005 train.episodes=1000"
  [damac_ent_tau0.01]="method=damac_ent algo.tau=0.01 train.episodes=1000"
  # the paper's DAMAC (entropy 0) collapses onto one action: does anything short of an entropy term stop it?
  [damac_tau0.01]="method=damac algo.tau=0.01 train.episodes=400"
  [damac_lr0.0001]="method=damac algo.lr_actor=0.0001 train.episodes=400"
  [damac_norm]="method=damac algo.normalise_rewards=true train.episodes=400"
  # 16 gradient steps per cycle instead of 4 at tau 0.001 (4x the updates per episode, about 3x the cost, so
  # 400 episodes: equal episodes up to 400, equal updates up to damac_ent_tau0.001's 1000 episodes)
  [damac_ent_upc16]="method=damac_ent algo.tau=0.001 train.updates_per_cycle=16 train.episodes=400"
  # MAAC's reward normalisation for DAMAC with the entropy bonus
  [damac_ent_norm]="method=damac_ent algo.tau=0.001 algo.normalise_rewards=true train.episodes=1000"
  # tau for MADDPG (maddpg-pytorch: 0.01)
  [maddpg_tau0.001]="method=maddpg algo.tau=0.001 train.episodes=1000"
  [maddpg_tau0.01]="method=maddpg algo.tau=0.01 train.episodes=1000"
  [maddpg_tau0.005]="method=maddpg algo.tau=0.005 train.episodes=1000"
  # from here on the code needs MAAC's raw-logit regulariser and algo.clip_per_agent (commit f42070d and later):
  # run them from a worktree of such a commit
  # each agent's networks clipped alone, as maddpg-pytorch does (ours: one norm over all agents)
  [maddpg_clip_per_agent]="method=maddpg algo.tau=0.001 algo.clip_per_agent=true train.episodes=1000"
  # tau for MAAC (the reference's 0.001) and its per-agent policy clip
  [maac_tau0.001]="method=maac algo.tau=0.001 train.episodes=1000"
  [maac_tau0.01]="method=maac algo.tau=0.01 train.episodes=1000"
  [maac_tau0.005]="method=maac algo.tau=0.005 train.episodes=1000"
  [maac_clip_per_agent]="method=maac algo.tau=0.001 algo.clip_per_agent=true train.episodes=1000"
)
order=(damac_ent_tau0.001 damac_ent_tau0.01 damac_ent_tau0.005 damac_tau0.01 damac_lr0.0001 damac_norm
       damac_ent_upc16 damac_ent_norm maddpg_tau0.001 maddpg_tau0.01 maddpg_tau0.005
       maddpg_clip_per_agent maac_tau0.001 maac_tau0.01 maac_tau0.005 maac_clip_per_agent)
[ "$#" -gt 0 ] && order=("$@")
mkdir -p "$out"
for name in "${order[@]}"; do
  [ -n "${experiments[$name]+x}" ] || { echo "decisive_experiments: unknown experiment $name; known: ${order[*]}" >&2; exit 2; }
  read -r -a settings <<< "${experiments[$name]}"
  command=(python -m torchrl_damac.train -m "hydra.sweep.dir=$out/$name" "hydra.sweep.subdir=." "${common[@]}" "${settings[@]}")
  echo "$(date -u +%FT%TZ) $name: ${command[*]}" | tee -a "$out/commands.txt"
  start=$(date +%s)
  "${command[@]}" >> "$out/$name.log" 2>&1
  echo "$(date -u +%FT%TZ) $name: done in $(( $(date +%s) - start )) s (commit $(git rev-parse --short HEAD))" | tee -a "$out/commands.txt"
done
