# @package _global_
# DAMAC with MAAC's entropy bonus (0.01 = 1 / reward_scale): our variant, which stops the policy
# collapse measured in benchmarks/RESULTS.md; "DAMAC (entropy 0.01)" in the tables.
defaults:
  - override /algo: damac
algo:
  beta: 1.0
  entropy_coeff: 0.01
