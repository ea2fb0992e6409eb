# MAAC (Iqbal and Sha, ICML 2019): DAMACLoss on the attention critic with MAAC's details.
# Values from the reference implementation's main.py (shariqiqbal2810/MAAC) unless noted; the
# paper's DAMAC shares them. off-policy: the replay schedule is train.*.
# Where we depart from the reference (each also in torchrl_damac/algorithms/maac.py's docstring):
# - the entropy term of the soft target is discounted with the value, y = r + gamma (Q' + c_H H(pi'));
#   the reference adds it undiscounted, y = r + gamma Q' - log pi'(a') / reward_scale (a gap of at most
#   (1 - gamma) c_H ln 5 = 1.6e-4 per step);
# - the attention critic's shared parameters get the summed gradient of the n agents' losses; the reference
#   scales those gradients by 1 / n (scale_shared_grads); Adam's step does not depend on that scale, the
#   clip and the weight decay's relative weight do;
# - the policies have no input BatchNorm (the reference's do), as DAMAC's, so MAAC and DAMAC differ only in
#   the critic and the options below;
# - "MAAC + lambda" (beta > 0) adds beta * lambda to the *normalised* rewards (normalise_rewards), so relative
#   to the rewards' spread it weighs about 5x less than in DAMAC, which does not normalise.
defaults:
  - maac_schema
name: maac
beta: 0.0               # MAAC has no lambda; algo.beta=1 is "MAAC + lambda", through the loss as in DAMAC
lambda_reading: next    # as DAMAC, when beta > 0
lambda_in_actor: true   # as DAMAC, when beta > 0
entropy_coeff: 0.01     # reference: 1 / reward_scale, reward_scale = 100
entropy_in_target: true # reference: soft value target (- log pi_target(a') / reward_scale)
gamma: 0.99             # reference
tau: 0.001              # reference
lr_actor: 0.001         # reference: pi_lr
lr_critic: 0.001        # reference: q_lr
hidden: 128             # reference: pol_hidden_dim = critic_hidden_dim = 128 (attention dim 128)
depth: 2                # ours: the actor's 2 hidden layers (reference: 2)
share_params: false     # reference: one policy per agent
heads: 4                # reference: attend_heads
attention_reg_coeff: 0.001  # reference: + 1e-3 * sum_heads mean (q_i.k_j)^2 per agent i, summed over i:
                            # the raw logits, before the softmax's 1/sqrt(d) (DAMACLoss does the same)
logits_reg_coeff: 0.001     # reference: 1e-3 * mean(policy logits^2)
input_norm: true        # reference: BatchNorm1d(affine=False) on the critic's inputs (policies' input norm: not done, see maac.py)
normalise_rewards: true # reference: rewards normalised per agent by the buffer's mean and std
max_grad_norm: 0.5      # reference: policies' gradient clip
critic_max_grad_norm: null  # null: reference's 10 * n_agents
clip_per_agent: true    # reference: each agent's policy clipped alone (false: one norm over all agents'; at these
                        # settings the clip never engages: with false, 3 seeds x 1000 episodes were identical)
critic_weight_decay: 0.001  # reference: critic Adam weight_decay
precision: fp32         # ours: fp32 | bf16 for the actor MLP (the attention critic stays float32)
