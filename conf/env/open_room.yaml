# An open room (not from the paper): its agents, episode length and routes are the header of
# torchrl_damac/envs/maps/open_room.txt; the env.* keys (conf/env/custom.yaml) override them.
defaults: [env_schema]
name: open_room
