preset: mappo_smax_3m
env:
  id: jaxmarl/SMAX-3m
  options:
    max_steps: 100
algo:
  name: ppo
  critic: independent
  num_envs: 32
  num_steps: 32
  lr: 0.003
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
  update_epochs: 4
  num_minibatches: 2
  normalize_advantages: true
network:
  kind: mast
  dim: 64
  heads: 4
  ff_hidden: 128
  seeds: 4
  actor_hidden:
  - 64
  critic_hidden:
  - 64
  activation: tanh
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
  total_updates: 150
  seeds: 3
  seed: 0
  chunk_updates: 0
  eval_episodes: 20
  eval_greedy: false
  eval_every: 15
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
