# SePS BPS-h (2): per-colour observation permutation, 30 agents in 3 colours
# The authors' 2020 scenario: 50-step episodes, reward 0.5 x minus the distance, velocity before position.
base: a2c_seps
env:
  id: bps_h-v0
  options: {groups: [10, 10, 10], max_cycles: 50, reward_scale: 0.5, velocity_first: true}
sharing:
  scheme: full
# Pre-training data: the smallest step count at which SePS's clustering (random data, K chosen) recovered
# the colours (5 of 5 seeds at 4,000, the sweep's lowest rung; benchmarks/seps_pretrain_steps.py,
# docs/seps.md).
seps:
  pretrain_steps: 4000
train:
  total_steps: null
  total_updates: 125000
