# The A2C of the SePS paper (8 environments, 5-step returns, Adam, 2x64 networks); a base for its tasks
algo:
  name: a2c
  critic: independent
  num_envs: 8
  num_steps: 5
  lr: 3.0e-4
  adam_eps: 1.0e-3
  anneal_lr: false
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
network:
  actor_hidden: [64, 64]
  critic_hidden: [64, 64]
  activation: relu
train:
  total_steps: 5000000
