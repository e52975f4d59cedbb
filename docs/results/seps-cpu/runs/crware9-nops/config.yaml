preset: crware_small_9ag_3col
env:
  id: crware-v0
  options:
    layout: small
    num_agents: 9
    num_colours: 3
    variant: seps2020
algo:
  name: a2c
  critic: independent
  num_envs: 8
  num_steps: 5
  lr: 0.0003
  adam_eps: 1.0e-05
  anneal_lr: false
  gamma: 0.99
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  normalize_values: false
  agent_loss: sum
  value_loss: squared
network:
  kind: mlp
  actor_hidden:
  - 64
  - 64
  critic_hidden:
  - 64
  - 64
  activation: relu
  actor_gru: 0
  gru_bptt: true
sharing:
  scheme: none
seps:
  data: random
  pretrain_steps: 32000
  num_envs: 8
  embedding_dim: 10
  k: 0
  kl_weight: 0.0001
  lr: 0.0003
  batch_size: 128
  epochs: 10
  one_group_ratio: 1.0
  seed_offset: 7919
train:
  total_steps: null
  total_updates: 25000
  seeds: 3
  seed: 0
  chunk_updates: 0
  log_every: 10
  eval_episodes: 10
  eval_greedy: false
  eval_every: 2500
  eval_options: {}
  tensorboard: false
  xla_options: {}
curriculum:
  demos: ''
  episodes: 32
  demo_seed: 0
  q: 0.1
  threshold: 0.8
  min_episodes: 64
  level_step: 1
  start_level: 0
  max_level: 0
  forward_reference: reset
  success_distance: null
