# PPO with MLP actors for the deployed return model (landmarks back to bases, 400 x 400 px arena, start and move noise): the deployment's second policy family
# The arena, moves (4 headings of 10 px), rewards and noise of the MAAC presets, with the potential-based
# progress reward (0.2 per px of the robots' summed distance to their targets): with the sparse reward
# alone PPO never met a success to learn from in 1M steps (uniformly random moves never reach both
# targets). Value normalisation and lr 1e-3: at lr 3e-4 without it the -1000 collisions swamped the
# value loss and the policy did not move in 500k steps (benchmarks/deploy_policies.py, docs/deployment.md).
# own_targets: success needs robot i at target i, the goal the broker assigns it (either pairing
# counts by default; a policy that swaps targets would never finish its task on the robots).
env:
  id: base_goal_continuous-v0
  options: {task: return, own_targets: true, start_noise: 3.0, move_noise: 1.0, progress_reward: 0.2}
algo:
  name: ppo
  num_envs: 16
  num_steps: 128
  lr: 0.001
  normalize_values: true
network:
  kind: mlp
  actor_hidden: [64, 64]
  critic_hidden: [64, 64]
sharing:
  scheme: none
train:
  total_steps: 500000
  seeds: 2
  eval_episodes: 200
  eval_greedy: true
