# PPO on the 12x12 area-coverage map of the observation-and-policy-design paper (Appendix A.2.1,
# Figure 5b: division of labour): 12x12 grid, 3 agents, 20% walls on one fixed map and fixed starts,
# with the 5x5 preset's PPO (2x64 actor and critic, rollouts of 500 steps in 10 environments, 1,000
# training iterations). The paper's 12x12 map is not published: map_seed 0 stands in (the 29
# walls it draws plus the 2 tiles they cut off: 113 free tiles; starts (10,5), (5,10), (9,2)).
# The paper gives no episode limit for this map; max_steps 300 (about 2.7 steps per free tile, the
# 5x5 preset's 100 for 20 free tiles being 5) is our choice: three agents need at least 37 moves each.
env:
  id: coverage-v0
  options: {height: 12, width: 12, num_agents: 3, wall_density: 0.2, random_map: false, map_seed: 0,
            max_steps: 300}
algo:
  name: ppo
  critic: independent
  num_envs: 10
  num_steps: 500
network:
  kind: mlp
  actor_hidden: [64, 64]
  critic_hidden: [64, 64]
sharing:
  scheme: full
train:
  total_steps: null
  total_updates: 1000
