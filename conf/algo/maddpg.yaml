# Discrete MADDPG (Lowe et al., NeurIPS 2017) as maddpg-pytorch runs it on MPE.
# off-policy: the replay schedule is train.* (the paper's shared settings, as for DAMAC).
# Where we depart from maddpg-pytorch (each also in torchrl_damac/algorithms/maddpg.py's docstring):
# - actor step: agent i's straight-through Gumbel sample, the other agents' current greedy actions
#   (maddpg-pytorch's choice; epymarl feeds the others' detached Gumbel samples instead);
# - the gradient-norm clip of 0.5 is maddpg-pytorch's, per agent (clip_per_agent: true); false clips all
#   agents' parameters together, which made MADDPG weaker in the measurement of benchmarks/RESULTS.md
#   ("What limits the off-policy family": 3 seeds x 1000 Bottleneck episodes);
# - all agents update at once, on one shared sample (maddpg-pytorch: agent by agent, each on its own sample).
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
clip_per_agent: true    # maddpg-pytorch: each agent's policy and critic clipped alone; false: one norm over all agents
