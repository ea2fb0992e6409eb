# @package _global_
# The Quick start (scripts/run.sh): DAMAC on Bottleneck that reaches its goals within minutes on two CPU
# cores. Three departures from the paper, chosen by the screening runs in benchmarks/RESULTS.md
# ("A Quick start that learns"); experiment=paper with method=damac is the paper's DAMAC.
defaults:
  - override /algo: damac
  - override /experiment: quick
algo:
  beta: 2.0             # paper: 1; with the steeper lambda below, 2 learnt fastest of 1 and 2 (our measurement)
  entropy_coeff: 0.01   # paper: 0; MAAC's soft actor-critic temperature, without which the policies collapse onto "down"
env:
  lambda_floor: 0.0     # Algorithm 2: 0.5 (lambda in [0.5, 1]); 0 spreads lambda over [0, 1], twice the slope
train:
  episodes: 1600        # the quick budget's 400 is too few to reach goals
  eval_every: 100
  checkpoint_every: 100  # a run killed (kill -9) loses at most 100 episodes; SIGTERM loses none
  threads: 2            # one run alone on two cores: both for the updates
