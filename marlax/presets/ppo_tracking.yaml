# PPO in the UAV swarm-tracking paper's setting (tracking_world), gamma 0.95. Predators and prey both
# learn with this one PPO, one parameter set per role (sharing by type), each agent from its own reward;
# sac_tracking has the prey scripted, sac_tracking_teams gives each role a learner of its own.
# Shaping: ppo_tracking_eq4 (Eq. 4) and ppo_tracking_eq5 (Eqs. 4 and 5); partial observability:
# --set env.options.obs_radius=0.5 (share of the arena's side, docs/observations.md).
base: tracking_world
algo:
  name: ppo
  critic: independent
  gamma: 0.95
  num_steps: 100
sharing:
  scheme: types
