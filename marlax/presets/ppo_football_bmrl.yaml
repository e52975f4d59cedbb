# PPO on football-v0 for the BMRL study (marlax reproduce bmrl): the network kind is the run's (MAST,
# MAT or MAPPO's MLP); academy 3 vs 1 with keeper; GRF's scoring and checkpoint rewards; value
# normalisation; 32 worlds x 100 steps per update (MAPPO's GRF rollouts are longer: at MAST's cost
# per step a 2-core CPU would wait minutes for one update), 5 epochs of 2 minibatches, Adam 5e-4 (the
# MAPPO paper's GRF rate); evaluation reports goal_rate, win_rate and goal_score (+1 a goal scored,
# -1 one conceded).
env:
  id: football-v0
  options:
    scenario: academy_3_vs_1_with_keeper
    rewards: scoring,checkpoints
algo:
  name: ppo
  critic: independent
  normalize_values: true
  num_envs: 32
  num_steps: 100
  num_minibatches: 2
  update_epochs: 5
  lr: 5.0e-4
sharing:
  scheme: full
train:
  total_steps: 3000000
