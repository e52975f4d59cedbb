# SAC predators in the tracking paper's cooperative setting (tracking_world): the two prey are scripted
# (env.options.scripted: agents 4 and 5 act uniformly at random), so the learner trains the 4 predators
# only, one shared parameter set (sharing.scheme=full; none gives independent policies). gamma 0.95;
# the paper does not give SAC's other settings: a learned temperature, 256-transition batches, and 32
# worlds stepped once per update with one gradient step, i.e. one gradient step per 32 environment steps
# (our choice for a CPU budget: SAC's gradient step, not the world, is its cost here).
base: tracking_world
env:
  options:
    scripted: [4, 5]
    script: random
algo:
  name: sac
  gamma: 0.95
  num_envs: 32
  num_steps: 1
  batch_size: 256
  buffer_size: 100000
  learning_starts: 2000
  # A 100k-transition buffer per seed would make every checkpoint tens of MB and slow; a resumed run
  # refills the buffer to learning_starts before it updates again (docs/learners_offpolicy.md).
  checkpoint_buffer: false
sharing:
  scheme: full
train:
  total_steps: 200000
