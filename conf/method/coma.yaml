# @package _global_
# The COMA baseline with conf/algo/coma.yaml's settings (beta = 0: no lambda).
defaults:
  - override /algo: coma
algo:
  beta: 0.0
