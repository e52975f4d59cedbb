# C-RWARE of the SePS paper (its cluster-count study): 9 agents in 3 colours, small warehouse
# The coloured rules of the authors' `color` branch (variant seps2020; docs/environments.md).
base: a2c_seps
env:
  id: crware-v0
  options: {layout: small, num_agents: 9, num_colours: 3, variant: seps2020}
# Pre-training data: the smallest step count at which SePS's clustering (random data, K chosen) recovered
# the colours on at least 4 of 5 seeds (3 of 5 at 16,000, none of 3 at 8,000; benchmarks/seps_pretrain_steps.py,
# docs/seps.md).
seps:
  pretrain_steps: 32000
train:
  total_steps: null
  total_updates: 125000
