# Discrete MADDPG (Lowe et al., NeurIPS 2017) as maddpg-pytorch runs it on MPE.
# off-policy: the replay schedule is train.* (the paper's shared settings, as for DAMAC).
defaults:
  - maddpg_schema
name: maddpg
beta: 0.0               # algo.beta=1 is "MADDPG + lambda": training rewards r + beta * lambda(o') (LambdaRewardShaping)
gamma: 0.99             # paper's shared setting (maddpg-pytorch: 0.95)
tau: 0.001              # paper's shared setting (maddpg-pytorch: 0.01)
lr_actor: 0.001         # paper's shared setting (maddpg-pytorch: 0.01)
lr_critic: 0.001        # paper's shared setting (maddpg-pytorch: 0.01)
hidden: 128             # paper's shared setting (maddpg-pytorch: 64)
depth: 2                # maddpg-pytorch: 2 hidden layers
share_params: false     # maddpg-pytorch: one policy per agent
logits_reg_coeff: 0.001 # maddpg-pytorch: 1e-3 * mean(logits^2) in the policy loss
temperature: 1.0        # maddpg-pytorch: straight-through Gumbel-softmax at temperature 1
max_grad_norm: 0.5      # maddpg-pytorch: clip_grad_norm 0.5 for policies and critics
critic_max_grad_norm: null  # null: max_grad_norm
