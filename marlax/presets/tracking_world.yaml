# The UAV swarm-tracking paper's simple_tag setting, with no learner of its own (the tracking presets
# build on it): 4 predators chase 2 prey, no obstacles, 100-step episodes, actions as two forces in
# [-1, 1], each predator rewarded for its own captures (the paper's Eq. 3), 64x64 actor and critic.
# Agents 0-3 are the predators (agent type 0), 4-5 the prey (type 1).
env:
  id: simple_tag-v4
  options:
    num_adversaries: 4
    num_good: 2
    num_obstacles: 0
    max_cycles: 100
    force_actions: true
    capture_reward: individual
network:
  kind: mlp
  actor_hidden: [64, 64]
  critic_hidden: [64, 64]
