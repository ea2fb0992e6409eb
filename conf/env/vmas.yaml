# A VMAS scenario through TorchRL's VmasEnv (pip install "torchrl_damac[vmas]"), discrete actions:
# `damac-train env=vmas env.scenario=give_way method=damac algo.beta=1`. VMAS's own map, agents and physics
# run; lambda (VmasLambda) is read off the walls of its world (docs/guide/lambda_any_env.md). Our maps' keys
# (map_file, routes, n_agents, agent_radius, cell_size, integrator, ...) are errors here: a scenario's own
# options go in env.scenario_kwargs, e.g. +env.scenario_kwargs.obs_noise=0.01 (+: a new key).
defaults:
  - env_schema
name: vmas
scenario: give_way        # give_way | passage | multi_give_way | ... (VMAS's scenarios whose agents have goals)
scenario_kwargs: {}       # the scenario's own options (VMAS's make_env **kwargs)
ignore_scenario_done: false  # true: drop the scenario's own episode end (passage needs it)
max_steps: 200            # episode length (StepCounter marks it truncated); give_way needs ~160 steps at full speed
num_envs: 8               # parallel rollouts
lambda_resolution: null   # lambda grid cell side; null: one agent diameter (finer where a thin wall needs it)
lambda_connectivity: 8    # 4 | 8
lambda_floor: 0.5         # lambda at the largest path cost: 0.5 is Algorithm 2
