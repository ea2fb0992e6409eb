# Crossing Corridor (paper Fig. 1a): 6 agents, 400 steps, two rooms joined by one corridor
defaults:
  - env_schema
name: crossing_corridor
num_envs: 8               # parallel rollouts (paper: 8)
max_steps: null           # null: the scenario's 400
n_agents: null            # null: the scenario's 6
integrator: velocity_first  # velocity_first (original MPE) | position_first (mpe2)
compile_step: false       # torch.compile the physics step
separate_spawns: true    # redraw overlapping starts; false: independent draws as in MPE (15% / 40% of resets overlap)
lambda_resolution: null   # lambda grid cell side; null: the map's 0.25 cells
lambda_connectivity: 8    # 4 | 8
lambda_floor: 0.5        # lambda at the largest path cost: 0.5 is Algorithm 2, 0 spreads lambda over [0, 1]
