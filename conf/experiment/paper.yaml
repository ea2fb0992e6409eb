# @package _global_
# The paper's setup (section V-A; counting as in MAAC): 8 rollouts, buffer 1e6, batch 1024,
# 4 updates after every 100 env steps across rollouts, 10k episodes.
env:
  num_envs: 8
train:
  episodes: 10000
  buffer_size: 1000000
  batch_size: 1024
  steps_per_update: 100
  updates_per_cycle: 4
  steps_per_batch: null    # parallel steps per collector batch; null: the largest divisor of the episode length up to 10
  eval_every: 200
  eval_episodes: 8
  checkpoint_every: 500
