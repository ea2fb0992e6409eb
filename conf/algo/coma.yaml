# COMA (Foerster et al., AAAI 2018) as pymarl's coma_learner trains it, on-policy: each batch of
# env.num_envs whole episodes is learnt from once (train.buffer_size etc. are not used).
# Where we depart from pymarl / epymarl (each also in torchrl_damac/algorithms/coma.py's docstring):
# - rewards: each agent learns from its own reward r_i (our scenarios' rewards are individual); pymarl and
#   epymarl's COMA take one common team reward;
# - the critic steps on critic_minibatches random minibatches of the batch's transitions (pymarl: one step
#   per time step, in reverse time order, on all episodes' transitions at that step);
# - the critic loss is summed over agents (pymarl: the mean), n times pymarl's under the same clip of 10;
#   Adam's steps do not depend on the loss's scale, the clip does (it acts n times sooner).
defaults:
  - coma_schema
name: coma
beta: 0.0               # algo.beta=1 is "COMA + lambda": training rewards r + beta * lambda(o') (LambdaRewardShaping)
gamma: 0.99             # pymarl
lmbda: 0.8              # pymarl: TD(lambda) of the critic target
lr_actor: 0.001         # the paper's shared setting (pymarl: lr 0.0005, RMSprop; Adam here as for every method)
lr_critic: 0.001        # the paper's shared setting (pymarl: critic_lr 0.0005)
hidden: 128             # paper's shared setting (pymarl: 64-unit GRU agent, 128-unit critic)
depth: 2                # paper's shared setting
share_params: false     # ours, as DAMAC (pymarl shares one agent network)
entropy_coeff: 0.0      # pymarl: none (epymarl: 0.001)
epsilon_start: 0.5      # pymarl: epsilon-mixed policy (1 - eps) softmax + eps / A ...
epsilon_finish: 0.01    # pymarl
epsilon_anneal_steps: 100000  # pymarl: env steps
critic_epochs: 1        # ours: passes over each batch for the critic
critic_minibatches: 200 # critic steps per pass: pymarl takes one per time step (200 on Bottleneck, of 8 transitions each)
target_update_interval: 200  # pymarl: K, the target critic is the critic copied at critic steps K, 2K, ...
max_grad_norm: 10.0     # pymarl: grad_norm_clip
critic_max_grad_norm: null   # null: max_grad_norm
