preset: ppo_tracking
env:
  id: simple_tag-v4
  options:
    num_adversaries: 4
    num_good: 2
    num_obstacles: 0
    max_cycles: 100
    force_actions: true
    capture_reward: individual
    scripted:
    - 4
    - 5
    script: random
algo:
  name: ppo
  critic: independent
  num_envs: 16
  num_steps: 100
  lr: 0.00025
  adam_eps: 1.0e-05
  anneal_lr: true
  gamma: 0.95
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
  scheme: none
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
  total_steps: 1000000
  total_updates: null
  seeds: 3
  seed: 0
  chunk_updates: 0
  log_every: 25
  eval_episodes: 20
  eval_greedy: false
  eval_every: 62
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
