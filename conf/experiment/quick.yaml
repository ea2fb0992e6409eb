# @package _global_
# A small budget that runs in minutes on two CPU cores (the README's run command).
# Same hyperparameters as the paper, fewer episodes.
env:
  num_envs: 8
train:
  episodes: 400
  buffer_size: 1000000
  batch_size: 1024
  steps_per_update: 100
  updates_per_cycle: 4
  steps_per_batch: null    # parallel steps per collector batch; null: the largest divisor of the episode length up to 10
  eval_every: 40
  eval_episodes: 8
  checkpoint_every: 80
