# IPPO with a shared GRU actor on level-based foraging 8x8, 2 agents, 3 food (Foraging-8x8-2p-3f-v3), tuned to learn fast
env:
  id: lbf-v0
  options: {size: 8, num_agents: 2, num_food: 3, min_player_level: 1, max_player_level: 2, max_steps: 50}
algo:
  name: ppo
  critic: independent
  num_envs: 64
  num_steps: 16
  lr: 3.0e-3
  ent_coef: 0.005
  # A short horizon makes waiting costly: with 0.99 greedy play stalled at 0.4-0.6 (agents blocking each
  # other repeat the same action forever); with 0.7 it reached 0.86 by 1M steps (sampled play: ~0.95 either way).
  gamma: 0.7
  update_epochs: 2
  num_minibatches: 2
network:
  # A shared recurrent actor as EPyMARL's (one 64-wide layer, then a GRU of 64): its memory lets greedy
  # play break ties that repeat (greedy 0.90 at 350-400k steps per seed, against 0.86 at 1M for the
  # feed-forward actor). Each step learns from the recurrent state its rollout stored: as sample-efficient
  # here as back-propagating through the 16-step rollouts, and the update costs 30% less.
  actor_hidden: [64]
  actor_gru: 64
  gru_bptt: false
sharing:
  scheme: full
train:
  total_steps: 1000000
  seeds: 3
