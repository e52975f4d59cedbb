preset: sac_tracking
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
    shaping:
    - pursuit
algo:
  name: sac
  num_envs: 8
  num_steps: 1
  buffer_size: 100000
  batch_size: 128
  learning_starts: 2000
  gradient_steps: 1
  gamma: 0.95
  checkpoint_buffer: false
  critic: independent
  actor_lr: 0.001
  critic_lr: 0.001
  alpha_lr: 0.001
  tau: 0.005
  alpha: 0.2
  autotune: true
  target_entropy_scale: 0.89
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
  total_steps: 400000
  total_updates: null
  seeds: 3
  seed: 0
  chunk_updates: 0
  log_every: 25
  eval_episodes: 20
  eval_greedy: false
  eval_every: 5000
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
