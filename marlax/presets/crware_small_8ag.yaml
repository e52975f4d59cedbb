# C-RWARE of the SePS paper: small warehouse, 8 agents in 2 colours
# The coloured rules of the authors' `color` branch (variant seps2020; docs/environments.md).
base: a2c_seps
env:
  id: crware-v0
  options: {layout: small, num_agents: 8, num_colours: 2, variant: seps2020}
# Pre-training data: the smallest step count at which SePS's clustering (random data, K chosen) recovered
# the colours (3 of 3 seeds at 16,000, none at 8,000; benchmarks/seps_pretrain_steps.py, docs/seps.md).
seps:
  pretrain_steps: 16000
train:
  total_steps: null
  total_updates: 125000
