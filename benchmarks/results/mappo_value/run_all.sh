#!/bin/bash
# two workers; each runs its share of the six runs serially and records wall time
cd /work/main && . .venv/bin/activate
one() {
  mode=$1; seed=$2; dir=/tmp/mappo_value/$mode/seed$seed
  start=$(date +%s.%N)
  nice -n 5 python -m torchrl_damac.train method=mappo algo.value=$mode seed=$seed train.episodes=1000 train.threads=1 logger=none train.progress=false train.figures=none hydra.run.dir=$dir > /tmp/mappo_value/$mode.seed$seed.log 2>&1
  rc=$?
  end=$(date +%s.%N)
  echo "$mode $seed rc=$rc wall_s=$(echo "$end - $start" | bc)" >> /tmp/mappo_value/walltimes.txt
}
( one per_agent 0; one team 0; one per_agent 2 ) &
( one team 1; one per_agent 1; one team 2 ) &
wait
echo all done >> /tmp/mappo_value/walltimes.txt
