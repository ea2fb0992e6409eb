# @package _global_
# The MAAC baseline with conf/algo/maac.yaml's settings (beta = 0: no lambda).
defaults:
  - override /algo: maac
algo:
  beta: 0.0
