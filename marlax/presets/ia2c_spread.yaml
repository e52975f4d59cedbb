# IA2C of the SePS paper (8 environments, 5-step returns) with full sharing on simple_spread
env:
  id: simple_spread-v3
algo:
  name: a2c
  num_envs: 8
  num_steps: 5
  lr: 3.0e-4
  anneal_lr: false
  max_grad_norm: 0.5
  ent_coef: 0.01
train:
  total_steps: 2000000
