# MASAC (SAC with a centralised critic Q(s, id_i, a_i), one shared parameter set) on simple_spread with 3
# agents and continuous actions, at BenchMARL 1.5.2's off-policy defaults with 64x64 networks: each
# update collects 6,000 steps (10 worlds x 600 steps), then takes 1,000 gradient steps of 128 transitions
# (6 env steps per gradient step) from a 1M-transition buffer; 100-step episodes as VMAS's simple_spread,
# Adam 5e-5, Polyak 0.005, gamma 0.99, initial temperature 1. benchmarks/offpolicy_throughput.py times it
# beside BenchMARL's MASAC. BenchMARL also clips gradient norms at 5; this SAC does not.
env:
  id: simple_spread-v3
  options:
    continuous_actions: true
    max_cycles: 100
algo:
  name: sac
  critic: centralised
  num_envs: 10
  num_steps: 600
  gradient_steps: 1000
  batch_size: 128
  buffer_size: 1000000
  learning_starts: 6000
  gamma: 0.99
  actor_lr: 5.0e-5
  critic_lr: 5.0e-5
  alpha_lr: 5.0e-5
  tau: 0.005
  alpha: 1.0
  checkpoint_buffer: false
network:
  actor_hidden: [64, 64]
  critic_hidden: [64, 64]
sharing:
  scheme: full
train:
  total_steps: 3000000
  chunk_updates: 1
