# ppo_tracking's world with the predators and the prey as two teams (algo.name=teams), each with its
# own PPO (ppo_tracking's settings: gamma 0.95, 100-step rollouts) and one parameter set per team.
base: tracking_world
algo:
  name: teams
  teams:
    - {name: predators, type: 0, algo: {name: ppo, gamma: 0.95, num_steps: 100}}
    - {name: prey, type: 1, algo: {name: ppo, gamma: 0.95, num_steps: 100}}
sharing:
  scheme: full
