# Sourced by the sweep scripts of benchmarks/ad_hoc/ (from the repository root:
# . benchmarks/ad_hoc/run_or_resume.sh): run_or_resume DIR EPISODES OVERRIDES... starts one app run in the
# background into DIR, skips it if its train.csv already holds EPISODES episodes, and resumes it
# exactly from its checkpoint if it has one (the checkpoint holds the replay buffer and RNG streams).
run_or_resume() {
  local dir="$1" episodes="$2"
  shift 2
  local run done_episodes=0
  run="$(basename "$dir")"
  [ -f "$dir/train.csv" ] && done_episodes=$(( $(wc -l < "$dir/train.csv") - 1 ))
  if [ "$done_episodes" -ge "$episodes" ]; then
    echo "$run: finished ($done_episodes episodes), skipped"
    return
  fi
  local args=("$@" train.episodes="$episodes")
  if [ -f "$dir/checkpoint.pt" ]; then
    echo "$run: resuming from its checkpoint"
    args=(resume="$dir" train.episodes="$episodes")
  fi
  python -m torchrl_damac.train "${args[@]}" hydra.run.dir="$dir" >> "$dir.log" 2>&1 &
}
