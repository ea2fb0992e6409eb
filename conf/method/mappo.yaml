# @package _global_
# The MAPPO baseline with conf/algo/mappo.yaml's settings (beta = 0: no lambda).
defaults:
  - override /algo: mappo
algo:
  beta: 0.0
