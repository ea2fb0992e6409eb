# @package _global_
# The MAPPO baseline with conf/algo/mappo.yaml's settings (beta = 0: no lambda; algo.value = per_agent:
# one centralised value per agent on its own reward; algo.value=team for one team value on the mean reward).
defaults:
  - override /algo: mappo
algo:
  beta: 0.0
