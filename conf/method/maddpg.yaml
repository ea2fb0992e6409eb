# @package _global_
# The MADDPG baseline with conf/algo/maddpg.yaml's settings (beta = 0: no lambda).
defaults:
  - override /algo: maddpg
algo:
  beta: 0.0
