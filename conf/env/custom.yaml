# Your own map: `damac-train env=custom env.map_file=docs/maps/two_doors.txt env.routes='[[S,G]]'
#   env.n_agents=2 env.max_steps=100`. The file is an ASCII map in the package's format (see
# torchrl_damac/envs/maps/): '#' wall, '.' free, a letter marks a free cell of that named area;
# every row has the same length, the first row is the top. lambda is computed on the map's own cells.
defaults:
  - env_schema
name: custom
map_file: ???             # path of the map file (required)
routes: ???               # [[spawn letter, goal letter], ...]: each agent draws one per episode (required)
n_agents: ???             # required
max_steps: ???            # episode length (required)
agent_radius: null        # null: 0.075, as in the paper's maps (0.15 diameter)
cell_size: 0.25           # side of one map character, world units
num_envs: 8               # parallel rollouts
integrator: velocity_first  # velocity_first (original MPE) | position_first (mpe2)
compile_step: false       # torch.compile the physics step
separate_spawns: true     # redraw overlapping starts; false: independent draws as in MPE
lambda_resolution: null   # lambda grid cell side; null: the map's cells
lambda_connectivity: 8    # 4 | 8
lambda_floor: 0.5         # lambda at the largest path cost: 0.5 is Algorithm 2, 0 spreads lambda over [0, 1]
