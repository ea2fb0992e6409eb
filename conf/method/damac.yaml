# @package _global_
# The paper's DAMAC (beta = 1, no entropy term); with algo.beta=0 it is the table's "DAMAC (beta=0)".
# A method is an algorithm with the settings of one row of the paper's tables (benchmarks/reproduce.py).
defaults:
  - override /algo: damac
algo:
  beta: 1.0
  entropy_coeff: 0.0
