# SAC predators in the tracking paper's cooperative setting (tracking_world): the two prey are scripted
# (env.options.scripted: agents 4 and 5 act uniformly at random), so the learner trains the 4 predators
# only, one shared parameter set (sharing.scheme=full; none gives independent policies). gamma 0.95;
# the paper does not give SAC's other settings, ours: a learned temperature, Adam 1e-3 for actor, critics
# and temperature, 128-transition batches, and 8 worlds stepped once per update with one gradient step
# (one gradient step per 8 environment steps: SAC's gradient step, not the world, is its cost on a CPU;
# measured, 60k steps per seed take the predators from 23 to over 500 against random prey).
base: tracking_world
env:
  options:
    scripted: [4, 5]
    script: random
algo:
  name: sac
  gamma: 0.95
  num_envs: 8
  num_steps: 1
  batch_size: 128
  actor_lr: 1.0e-3
  critic_lr: 1.0e-3
  alpha_lr: 1.0e-3
  buffer_size: 100000
  learning_starts: 2000
  # A 100k-transition buffer per seed would make every checkpoint tens of MB and slow; a resumed run
  # refills the buffer to learning_starts before it updates again (docs/learners_offpolicy.md).
  checkpoint_buffer: false
sharing:
  scheme: full
train:
  total_steps: 200000
