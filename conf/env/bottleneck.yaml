# Bottleneck (paper Fig. 1b): 3 agents, 200 steps, one opening that fits one agent
defaults:
  - env_schema
name: bottleneck
num_envs: 8               # parallel rollouts (paper: 8)
max_steps: null           # null: the scenario's 200
n_agents: null            # null: the scenario's 3
integrator: velocity_first  # velocity_first (original MPE) | position_first (mpe2)
compile_step: false       # torch.compile the physics step
separate_spawns: true    # redraw overlapping starts; false: independent draws as in MPE (15% / 40% of resets overlap)
lambda_resolution: null   # lambda grid cell side; null: the map's 0.25 cells
lambda_connectivity: 8    # 4 | 8
lambda_floor: 0.5        # lambda at the largest path cost: 0.5 is Algorithm 2, 0 spreads lambda over [0, 1]
