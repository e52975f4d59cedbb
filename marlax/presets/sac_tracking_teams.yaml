# The tracking paper's cooperative-competitive setting (tracking_world): the predators and the prey are
# two teams, each with its own SAC (sac_tracking's settings) and its own reward, trained together in one
# program (algo.name=teams). The experiment's sharing applies to every team (one parameter set per team
# here; sharing.scheme=none: independent policies); a team's own sharing section overrides it.
base: tracking_world
algo:
  name: teams
  teams:
    - name: predators
      type: 0
      algo: {name: sac, gamma: 0.95, num_envs: 8, num_steps: 1, batch_size: 128, buffer_size: 100000,
             actor_lr: 1.0e-3, critic_lr: 1.0e-3, alpha_lr: 1.0e-3,
             learning_starts: 2000,
             checkpoint_buffer: false}
    - name: prey
      type: 1
      algo: {name: sac, gamma: 0.95, num_envs: 8, num_steps: 1, batch_size: 128, buffer_size: 100000,
             actor_lr: 1.0e-3, critic_lr: 1.0e-3, alpha_lr: 1.0e-3,
             learning_starts: 2000,
             checkpoint_buffer: false}
sharing:
  scheme: full
train:
  total_steps: 400000
