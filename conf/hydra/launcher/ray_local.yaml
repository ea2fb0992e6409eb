# @package hydra.launcher
# Ray through hydra-ray-launcher (pip install 'torchrl_damac[launchers]'); use with
#   damac-train -m hydra/launcher=ray_local seed=0,1,2 algo.beta=0,1
defaults:
  - ray
ray:
  init:
    num_cpus: null
  remote:
    num_cpus: 1
