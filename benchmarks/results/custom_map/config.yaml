env:
  name: custom
  num_envs: 8
  max_steps: 100
  n_agents: 2
  integrator: velocity_first
  compile_step: false
  separate_spawns: true
  lambda_resolution: null
  lambda_connectivity: 8
  lambda_floor: 0.5
  map_file: docs/maps/two_doors.txt
  routes:
  - - S
    - G
  agent_radius: null
  cell_size: 0.25
algo:
  name: damac
  beta: 1.0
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
  episodes: 1600
  buffer_size: 1000000
  batch_size: 1024
  steps_per_update: 100
  updates_per_cycle: 4
  steps_per_batch: null
  eval_every: 100
  eval_episodes: 8
  eval_seed: 12345
  checkpoint_every: 80
  checkpoint_buffer: false
  heatmap_episodes: 8
  progress: false
  threads: 1
logger:
  backend: none
  project: torchrl_damac
  offline: true
seed: 0
device: cpu
resume: null
