# MAAC (linear critic and actors) for the deployed outbound model: bases to landmarks in the 400 x 400 px arena, with start and move noise (sim-to-real paper, Section 3.2)
# Kept from the paper: the arena, bases, landmarks, 4 moves of 10 px, -1000 / +100 / -1 rewards,
# 10 px collision and 5 px success radii, Table 1 actor features, the critic's distance features,
# alpha_omega 0.0025 and gamma 0.99 (Table 2), one parameter vector per robot.
# Departures, measured (benchmarks/deploy_policies.py, docs/deployment.md):
# - start_noise 3 px (uniform) and move_noise 1 px (Gaussian, per 10 px move), so the policy meets
#   the jitter of the emulated arena; the paper trained without noise.
# - alpha_theta 0.005 instead of Table 2's 0.05: at 0.05 no seed of three succeeded in 1000 episodes
#   (the one inspected pushed a robot against a wall); at 0.01 one seed of two learned.
# - 3000 episodes instead of 1000: at 1000 the greedy policies reached the landmarks but dithered
#   outside the 5 px radius (119, 8 and 164 of 200 greedy episodes succeeded).
# - episodes of at most 200 steps (the world's limit) instead of the grid's 100.
# own_targets: success needs robot i at target i, the goal the broker assigns it (either pairing
# counts by default; a policy that swaps targets would never finish its task on the robots).
env:
  id: base_goal_continuous-v0
  options: {task: outbound, own_targets: true, start_noise: 3.0, move_noise: 1.0}
algo:
  name: maac
  actor_lr: 0.005
  episode_steps: 200
network:
  # Softmax actors with 4 x 10 = 40 preference weights per robot over its own Table 1 features.
  kind: linear
sharing:
  scheme: none
train:
  # One update is one episode of at most 200 steps: 600000 steps are 3000 episodes.
  total_steps: 600000
  seeds: 3
  eval_episodes: 200
  eval_greedy: true
