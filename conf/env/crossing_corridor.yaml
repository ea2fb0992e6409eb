# Crossing Corridor (the paper's Fig. 1a): its agents, episode length and routes are the header of
# torchrl_damac/envs/maps/crossing_corridor.txt; the env.* keys (conf/env/custom.yaml) override them.
defaults: [env_schema]
name: crossing_corridor
