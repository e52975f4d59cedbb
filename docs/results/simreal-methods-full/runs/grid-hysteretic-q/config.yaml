preset: hysteretic_q_base_goal
env:
  id: base_goal-v0
  options: {}
algo:
  name: hysteretic_q
  num_envs: 1
  episode_steps: 100
  gamma: 0.99
  epsilon_start: 0.8
  epsilon_end: 0.1
  epsilon_episodes: 1000
  lr_increase: 0.05
  lr_decrease: 0.005
network:
  kind: linear
  joint: false
  bias: false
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
  total_steps: 100000
  total_updates: null
  seeds: 10
  seed: 0
  chunk_updates: 0
  eval_episodes: 10
  eval_greedy: true
  eval_every: 100
  eval_options: {}
  tensorboard: false
curriculum:
  demos: ''
  q: 0.1
  threshold: 0.8
  min_episodes: 64
  level_step: 1
  start_level: 0
  max_level: 0
  forward_reference: reset
  success_distance: null
