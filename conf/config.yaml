# torchrl_damac training app: `damac-train env=bottleneck algo=damac algo.beta=0 seed=3 train.episodes=200 logger=csv`
defaults:
  - run_schema          # typed schema (torchrl_damac.train.config.RunConfig): unknown keys are errors
  - env: bottleneck     # a map of torchrl_damac/envs/maps/ by its stem (bottleneck | crossing_corridor | open_room | ...) | custom (env.map_file: your ASCII map)
  - algo: damac         # damac | maac | coma | maddpg | mappo
  - logger: csv         # csv | wandb | tensorboard | mlflow | none (tensorboard, mlflow: optional extras)
  - experiment: quick   # quick (minutes on two cores) | paper (section V-A)
  - method: null        # optional: a row of the paper's tables (damac | damac_ent | maac | coma | maddpg | mappo), sets algo
  - _self_

seed: 0                 # seeds networks, env starts and sampling
device: cpu             # cpu | cuda | cuda:K | mps
resume: null            # a run directory (or its checkpoint.pt) to continue exactly; auto: this run's own directory, if it has a checkpoint (sweeps)

# run directories: outputs/<env>/<algo>_beta<beta>/seed<k>/<date>, <env> the map (bottleneck), or with the
# VMAS scenario or the map file's stem (vmas_give_way, custom_two_doors: torchrl_damac.train.config.run_dir_env)
hydra:
  run:
    dir: outputs/${damac_env_dir:${env.name},${oc.select:env.scenario,null},${oc.select:env.map_file,null}}/${algo.name}_beta${algo.beta}/seed${seed}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${damac_env_dir:${env.name},${oc.select:env.scenario,null},${oc.select:env.map_file,null}}/${algo.name}_beta${algo.beta}/seed${seed}
  job:
    chdir: false
