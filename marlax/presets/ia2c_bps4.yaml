# SePS BPS (4): blind particle spread, 30 agents in 5 colours of unequal size
# The authors' 2020 scenario: 50-step episodes, reward 0.5 x minus the distance, velocity before position.
base: a2c_seps
env:
  id: bps-v0
  options: {groups: [3, 3, 3, 12, 9], max_cycles: 50, reward_scale: 0.5, velocity_first: true}
sharing:
  scheme: full
# Pre-training data: the smallest step count at which SePS's clustering (random data, K chosen) recovered
# the colours (3 of 3 seeds at 64,000, 1 of 3 at 32,000, none at 4,000-16,000;
# benchmarks/seps_pretrain_steps.py, docs/seps.md).
seps:
  pretrain_steps: 64000
train:
  total_steps: null
  total_updates: 125000
