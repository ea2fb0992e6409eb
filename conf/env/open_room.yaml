# Not from the paper: one agent crossing an empty room in 25 steps (a quick sanity check)
defaults:
  - env_schema
name: open_room
num_envs: 8
max_steps: null           # null: the scenario's 25
n_agents: null            # null: the scenario's 1
integrator: velocity_first
compile_step: false       # torch.compile the physics step
separate_spawns: true    # redraw overlapping starts; false: independent draws as in MPE (15% / 40% of resets overlap)
lambda_resolution: null
lambda_connectivity: 8
lambda_floor: 0.5        # lambda at the largest path cost: 0.5 is Algorithm 2, 0 spreads lambda over [0, 1]
