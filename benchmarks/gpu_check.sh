#!/usr/bin/env bash
# The one prepared GPU check (under 8 minutes on one H100-class GPU): the tests marked gpu, env throughput
# up to B = 65536, update throughput per algorithm, and a 200-episode run on the GPU beside the same run
# on the CPU. Everything it prints goes to $OUT/gpu_check.md (default benchmarks/results/gpu_check.md).
#   benchmarks/gpu_check.sh                 # on a machine with CUDA, after scripts/setup.sh
#   DEVICE=cpu QUICK=1 benchmarks/gpu_check.sh   # the same steps on the CPU at tiny sizes (checks the script)
# Each step has its own time limit, so one slow step cannot use up the machine.
set -uo pipefail
cd "$(dirname "$0")/.."
[ -d "${VENV:-.venv}" ] && . "${VENV:-.venv}/bin/activate"
DEVICE="${DEVICE:-cuda}"
OUT="${OUT:-benchmarks/results}"
mkdir -p "$OUT"
REPORT="$OUT/gpu_check.md"
if [ -n "${QUICK:-}" ]; then
  BATCHES="64 1024"; SECONDS_PER=0.5; EPISODES=16; STEPS=20
else
  BATCHES="1024 8192 65536"; SECONDS_PER=3; EPISODES=200; STEPS=100
fi
step() {  # step LIMIT_S TITLE COMMAND...: run with a time limit, its output into the report
  local limit="$1" title="$2"; shift 2
  echo "## $title" >> "$REPORT"; echo >> "$REPORT"; echo '```' >> "$REPORT"
  echo "\$ $*" >> "$REPORT"
  local start=$SECONDS
  timeout "$limit" "$@" 2>&1 | grep -v '\[torchrl\]\[INFO\]' | tee -a "$REPORT"
  local rc=${PIPESTATUS[0]}
  echo "(exit $rc, $((SECONDS - start)) s)" >> "$REPORT"; echo '```' >> "$REPORT"; echo >> "$REPORT"
}
{
  echo "# GPU check ($(date -u +%Y-%m-%dT%H:%MZ), commit $(git rev-parse --short HEAD 2>/dev/null))"
  echo
  python - <<'EOF'
import torch
print(f"- torch {torch.__version__}, CUDA {torch.version.cuda}")
print("- device: " + (torch.cuda.get_device_name(0) if torch.cuda.is_available() else "no CUDA device"))
EOF
  echo
} > "$REPORT"
step 120 "Tests marked gpu" python -m pytest -m gpu tests/test_gpu.py -q
step 150 "Env throughput on $DEVICE (ours; VMAS on the CPU as the peer)" \
  python -m benchmarks.env_throughput --device "$DEVICE" --batch-sizes $BATCHES --steps $STEPS --repeats 3 \
  --scenarios bottleneck crossing_corridor --peer-budget 5
step 120 "Update throughput per algorithm on $DEVICE (batch 1024)" \
  python -m benchmarks.update_throughput --algorithms --device "$DEVICE" --seconds $SECONDS_PER
for device in "$DEVICE" cpu; do
  step 150 "A $EPISODES-episode run on $device (paper preset, Bottleneck)" \
    /usr/bin/time -f "wall %e s, max RSS %M KB" python -m torchrl_damac.train experiment=paper device=$device \
    train.episodes=$EPISODES train.eval_every=0 train.checkpoint_every=0 train.progress=false logger=none \
    hydra.run.dir="$OUT/gpu_check_runs/$device"
done
if python -m torchrl_damac.train --cfg job train.num_seeds=2 > /dev/null 2>&1; then
  for seeds in 1 6; do
    step 150 "train.num_seeds=$seeds on $DEVICE ($EPISODES episodes)" \
      /usr/bin/time -f "wall %e s" python -m torchrl_damac.train experiment=paper device=$DEVICE train.num_seeds=$seeds \
      train.episodes=$EPISODES train.eval_every=0 train.checkpoint_every=0 train.progress=false logger=none \
      hydra.run.dir="$OUT/gpu_check_runs/seeds$seeds"
  done
else
  echo "## train.num_seeds scaling: skipped (this version of the app has no train.num_seeds)" >> "$REPORT"
fi
echo "report: $REPORT"
