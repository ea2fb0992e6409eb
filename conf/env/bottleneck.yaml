# Bottleneck (the paper's Fig. 1b): its agents, episode length and routes are the header of
# torchrl_damac/envs/maps/bottleneck.txt; the env.* keys (conf/env/custom.yaml) override them.
defaults: [env_schema]
name: bottleneck
