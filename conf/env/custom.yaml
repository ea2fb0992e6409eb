# Your own map, one file: `damac-train env.map_file=docs/maps/two_doors.txt` (the same as
# `damac-train env=custom env.map_file=docs/maps/two_doors.txt`, which the app makes of it). A map file is a
# header of settings (`# n_agents: 2`, `# max_steps: 100`, `# routes: S->G`, ...) above an ASCII map
# ('#' wall, '.' free, a letter marks a free cell of that named area); docs/guide/maps.md describes it.
# The package's own maps need no config file: env=<name> and env.name=<name> pick
# torchrl_damac/envs/maps/<name>.txt (bottleneck, crossing_corridor, open_room, any map file put there),
# registered from that folder by torchrl_damac.train.config.register_configs. Any env.* key below that is
# set overrides the map's header.
defaults:
  - env_schema
name: custom
map_file: ???             # path of the map file (required)
routes: null              # [[spawn letter, goal letter], ...]; null: the header's `# routes:`
n_agents: null            # null: the header's `# n_agents:`
max_steps: null           # episode length; null: the header's `# max_steps:`
agent_radius: null        # null: the header's, else 0.075 (the paper's maps: 0.15 diameter)
cell_size: null           # side of one map character in world units; null: the header's, else 0.25
num_envs: 8               # parallel rollouts
integrator: velocity_first  # velocity_first (original MPE) | position_first (mpe2)
compile_step: false       # torch.compile the physics step
separate_spawns: true     # redraw overlapping starts; false: independent draws as in MPE
lambda_resolution: null   # lambda grid cell side; null: the map's cells
lambda_connectivity: 8    # 4 | 8
lambda_floor: 0.5         # lambda at the largest path cost: 0.5 is Algorithm 2, 0 spreads lambda over [0, 1]
