# @package hydra.launcher
# SLURM through hydra-submitit-launcher (pip install 'torchrl_damac[launchers]'); use with
#   damac-train -m hydra/launcher=submitit_slurm_cpu seed=0,1,2,3,4,5 algo.beta=0,1
defaults:
  - submitit_slurm
timeout_min: 720
cpus_per_task: 2
mem_gb: 8
nodes: 1
tasks_per_node: 1
