preset: ppo_football_bmrl
env:
  id: football-v0
  options:
    scenario: 5_vs_5
    rewards: scoring
    max_steps: 400
    shaping:
    - possession
    - score
    - out
    - passes
    - yellow
    - position
algo:
  name: ppo
  critic: centralised
  num_envs: 32
  num_steps: 100
  lr: 0.0005
  adam_eps: 1.0e-05
  anneal_lr: true
  gamma: 0.99
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  normalize_values: true
  agent_loss: mean
  value_loss: half_squared
  gae_lambda: 0.95
  clip_eps: 0.2
  update_epochs: 5
  num_minibatches: 2
  normalize_advantages: true
network:
  kind: mlp
  actor_hidden:
  - 128
  - 128
  critic_hidden:
  - 128
  - 128
  activation: tanh
  actor_gru: 0
  gru_bptt: true
sharing:
  scheme: full
seps:
  data: random
  pretrain_steps: 8000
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
  total_steps: 64000
  total_updates: null
  seeds: 3
  seed: 0
  chunk_updates: 0
  eval_episodes: 16
  eval_greedy: false
  eval_every: 5
  eval_options: {}
  tensorboard: false
  xla_options: {}
curriculum:
  demos: script
  episodes: 3
  demo_seed: 0
  q: 0.1
  threshold: 0.7
  min_episodes: 32
  level_step: 10
  start_level: 0
  max_level: 0
  forward_reference: reset
  success_distance: null
