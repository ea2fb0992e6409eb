# DAMAC (paper section IV, hyperparameters of section V-A)
defaults:
  - algo_schema
name: damac
beta: 1.0               # weight of lambda in eq. 1-3; 0 = DAMAC without domain knowledge
lambda_reading: next    # next: lambda(o_{t+1}) (utility of where the action led) | current: lambda(o_t)
lambda_in_actor: true   # beta * lambda added to the advantage in the actor loss, as eq. 3 (false: critic only)
entropy_coeff: 0.0      # entropy bonus (0 in DAMAC); 0.01 stops the policy collapse (benchmarks/RESULTS.md)
gamma: 0.99             # discount
tau: 0.001              # soft update of target critic and target policy
lr_actor: 0.001         # Adam
lr_critic: 0.001        # Adam
hidden: 128             # width of the 2 hidden layers
depth: 2                # hidden layers
share_params: false     # one network for all agents
max_grad_norm: null     # gradient clipping (none in the paper)
normalise_rewards: false  # MAAC's: sampled r_i -> (r_i - mean_i) / std_i over the buffer; lambda stays raw
