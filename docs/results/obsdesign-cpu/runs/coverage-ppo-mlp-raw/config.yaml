preset: ppo_coverage_5x5
env:
  id: coverage-v0
  options:
    height: 5
    width: 5
    num_agents: 3
    wall_density: 0.2
    random_map: false
    map_seed: 0
algo:
  name: ppo
  critic: independent
  num_envs: 10
  num_steps: 500
  lr: 0.00025
  adam_eps: 1.0e-05
  anneal_lr: true
  gamma: 0.99
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  normalize_values: false
  agent_loss: mean
  value_loss: half_squared
  gae_lambda: 0.95
  clip_eps: 0.2
  update_epochs: 4
  num_minibatches: 4
  normalize_advantages: true
network:
  kind: mlp
  actor_hidden:
  - 64
  - 64
  critic_hidden:
  - 64
  - 64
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
  total_steps: null
  total_updates: 1000
  seeds: 3
  seed: 0
  chunk_updates: 0
  log_every: 1
  eval_episodes: 50
  eval_greedy: true
  eval_every: 50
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
