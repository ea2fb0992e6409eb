# MAPPO (Yu et al., NeurIPS 2022) through TorchRL's MAPPOLoss + MultiAgentGAE, set up as TorchRL's
# multi-agent example (sota-implementations/multiagent/mappo_ippo.py). On-policy: each batch of
# env.num_envs whole episodes is learnt from once (train.buffer_size etc. are not used).
# Where we depart from the MAPPO paper (also in torchrl_damac/algorithms/mappo.py's docstring):
# - one Adam for actor and critic at lr_actor (the paper: one optimiser each);
# - the value loss is MAPPOLoss's smooth L1 (the paper's Huber loss) without value normalisation (the paper
#   normalises value targets, PopArt-style; MAPPOLoss(value_norm=...) would add it).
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
share_params: true      # MAPPO paper and TorchRL's example: one actor for all agents (and one per-agent critic, below)
# The value network. TorchRL's MAPPO example (MultiAgentMLP(centralized=True, share_params=True)) gives every
# agent the same value, as its tasks have team rewards; the MAPPO paper (Yu et al. 2022) feeds its centralised
# value an agent-specific global state (global state | the agent's own observation), one value per agent.
# Our rewards are per agent (own distance, own collisions, shared at-goal count), so we default to
#   per_agent: V_i(o_1..o_n) fitted to agent i's own return (share_params: one MLP on [o_1..o_n | o_i | onehot(i)],
#              else one MLP per agent on [o_1..o_n]); GAE on each agent's own reward and value
#   team:      the example's one shared value, GAE on the team reward = the agents' mean reward (every agent
#              gets the team advantage and maximises the team return)
# Measured on Bottleneck, 3 seeds each, 1000 episodes (benchmarks/results/mappo_value, RESULTS.md "MAPPO's
# value"): per_agent ended at greedy success 0.96 (mean), team at 0.89: a direction, not a finding.
value: per_agent
epochs: 10              # MAPPO paper (MPE: 10-15)
minibatches: 4          # ours (MAPPO paper, MPE: 1; TorchRL's example: 15)
critic_coeff: 1.0       # TorchRL's default
max_grad_norm: 10.0     # MAPPO paper (TorchRL's example: 40)
critic_max_grad_norm: null   # unused: one optimiser
