# MAPPO on football-v0's academy 3 vs 1 with keeper: the three attackers are the agents (the keeper
# plays by the built-in script) against a centre back and a keeper; GRF's scoring and checkpoint
# rewards, as the MAPPO paper trains on GRF; a centralised critic on the global state with value
# normalisation; 128 worlds x 100 steps per update, Adam 5e-4 (the MAPPO paper's GRF rate); evaluation
# reports goal_rate, the share of episodes with a goal.
env:
  id: football-v0
  options:
    scenario: academy_3_vs_1_with_keeper
    rewards: scoring,checkpoints
algo:
  name: ppo
  critic: centralised
  normalize_values: true
  num_envs: 128
  num_steps: 100
  num_minibatches: 2
  update_epochs: 5
  lr: 5.0e-4
network:
  actor_hidden: [128, 128]
  critic_hidden: [128, 128]
sharing:
  scheme: full
train:
  total_steps: 4500000
