# DAMAC (Saeed, Cullen, Erfani, Alpcan, IJCNN 2021; section IV, hyperparameters of section V-A)
# off-policy: the replay schedule is train.* (buffer 1e6, batch 1024, 4 updates per 100 env steps)
defaults:
  - damac_schema
name: damac
beta: 1.0               # paper: weight of lambda in eq. 1-3; 0 = DAMAC without domain knowledge
lambda_reading: next    # ours: lambda(o_{t+1}) (utility of where the action led, eq. 1) | current: lambda(o_t) (Algorithm 1)
lambda_in_actor: true   # paper eq. 3: beta * lambda in the actor's weight (false: critic only)
entropy_coeff: 0.0      # paper: none; 0.01 stops the policy collapse (our measurement, benchmarks/RESULTS.md)
entropy_in_target: true # with entropy_coeff > 0: + entropy_coeff * H(pi_target(o')) in the bootstrap (MAAC's soft value)
gamma: 0.99             # paper V-A
tau: 0.001              # paper V-A: soft update of target critic and target policy
lr_actor: 0.001         # paper V-A: Adam
lr_critic: 0.001        # paper V-A: Adam
hidden: 128             # paper V-A: width of the 2 hidden layers
depth: 2                # paper V-A
share_params: false     # paper: one network per agent
max_grad_norm: null     # paper: no gradient clipping
critic_max_grad_norm: null  # null: max_grad_norm
clip_per_agent: false   # with max_grad_norm: true clips each agent's policy alone
normalise_rewards: false  # MAAC's: sampled r_i -> (r_i - mean_i) / std_i over the buffer; lambda stays raw
precision: fp32         # ours: fp32 | bf16 (the MLPs in bfloat16, float32 master weights; learns as fp32 does over 3 Quick start seeds, benchmarks/RESULTS.md "bfloat16"; on CPUs without bf16 GEMMs no faster)
