# MAPPO (Yu et al., NeurIPS 2022) through TorchRL's MAPPOLoss + MultiAgentGAE, set up as TorchRL's
# multi-agent example (sota-implementations/multiagent/mappo_ippo.py). On-policy: each batch of
# env.num_envs whole episodes is learnt from once (train.buffer_size etc. are not used).
defaults:
  - mappo_schema
name: mappo
beta: 0.0               # algo.beta=1 is "MAPPO + lambda": training rewards r + beta * lambda(o') (LambdaRewardShaping)
gamma: 0.99             # MAPPO paper (TorchRL's example: 0.9, for 100-step tasks)
gae_lambda: 0.95        # MAPPO paper (TorchRL's example: 0.9)
clip_epsilon: 0.2       # MAPPO paper and TorchRL's example
entropy_coeff: 0.01     # MAPPO paper (TorchRL's example: 0)
lr_actor: 0.0005        # one Adam for actor and critic (MAPPO paper, MPE: 7e-4; TorchRL's example: 5e-5 with 45 epochs)
lr_critic: 0.0005       # unused: one optimiser at lr_actor
hidden: 128             # paper's shared setting (MAPPO paper: 64)
depth: 2                # MAPPO paper and TorchRL's example
share_params: true      # MAPPO paper and TorchRL's example: one actor for all agents
epochs: 10              # MAPPO paper (MPE: 10-15)
minibatches: 4          # ours (MAPPO paper, MPE: 1; TorchRL's example: 15)
critic_coeff: 1.0       # TorchRL's default
max_grad_norm: 10.0     # MAPPO paper (TorchRL's example: 40)
critic_max_grad_norm: null   # unused: one optimiser
