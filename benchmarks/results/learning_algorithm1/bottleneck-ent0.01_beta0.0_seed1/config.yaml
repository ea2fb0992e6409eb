env:
  name: bottleneck
  num_envs: 8
  max_steps: null
  n_agents: null
  integrator: velocity_first
  compile_step: false
  separate_spawns: true
  lambda_resolution: null
  lambda_connectivity: 8
  lambda_floor: 0.5
algo:
  name: damac
  beta: 0.0
  lambda_reading: next
  lambda_in_actor: true
  entropy_coeff: 0.01
  gamma: 0.99
  tau: 0.001
  lr_actor: 0.001
  lr_critic: 0.001
  hidden: 128
  depth: 2
  share_params: false
  max_grad_norm: null
  normalise_rewards: false
train:
  episodes: 2000
  buffer_size: 1000000
  batch_size: 1024
  steps_per_update: 100
  updates_per_cycle: 4
  steps_per_batch: 10
  eval_every: 200
  eval_episodes: 8
  eval_seed: 12345
  checkpoint_every: 250
  checkpoint_buffer: true
  heatmap_episodes: 8
  progress: false
  threads: 1
logger:
  backend: none
  project: torchrl_damac
  offline: true
seed: 1
device: cpu
resume: null
