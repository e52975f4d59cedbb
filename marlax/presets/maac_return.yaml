# MAAC (linear critic and actors) for the deployed return model: landmarks back to bases in the 400 x 400 px arena, with start and move noise (sim-to-real paper, Section 3.2)
# The outbound preset's settings (see maac_outbound.yaml) with the task reversed, and further departures,
# measured with benchmarks/deploy_policies.py (docs/deployment.md):
# - progress_reward 0.2: potential-based shaping, 0.2 per px the robots' summed distance to the bases
#   shrinks (the optimal policy is unchanged). With the paper's sparse reward alone no seed of three
#   succeeded in 3000-5000 episodes: uniformly random moves never reach both bases, and the linear
#   critic's robot-to-robot distance paid the actors for following each other.
# - 8 headings (the diagonals, 10 px) and 6000 episodes: with 4 headings and the shaping, 1 to 3 seeds
#   of three learned depending on the reward's scale; with 8 every seed did.
# own_targets: success needs robot i at target i, the goal the broker assigns it (either pairing
# counts by default; a policy that swaps targets would never finish its task on the robots).
env:
  id: base_goal_continuous-v0
  options: {task: return, own_targets: true, start_noise: 3.0, move_noise: 1.0, num_headings: 8, progress_reward: 0.2}
algo:
  name: maac
  actor_lr: 0.005
  episode_steps: 200
network:
  kind: linear
sharing:
  scheme: none
train:
  # One update is one episode of at most 200 steps: 1200000 steps are 6000 episodes.
  total_steps: 1200000
  seeds: 3
  eval_episodes: 200
  eval_greedy: true
