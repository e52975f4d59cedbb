# IPPO with full sharing on level-based foraging 8x8, 2 agents, 3 food (Foraging-8x8-2p-3f-v3), tuned to learn fast
env:
  id: lbf-v0
  options: {size: 8, num_agents: 2, num_food: 3, min_player_level: 1, max_player_level: 2, max_steps: 50}
algo:
  name: ppo
  critic: independent
  num_envs: 64
  num_steps: 16
  lr: 3.0e-3
  ent_coef: 0.02
  update_epochs: 2
  num_minibatches: 2
sharing:
  scheme: full
train:
  total_steps: 1000000
  seeds: 3
