# C-RWARE of the SePS paper: tiny warehouse, 4 agents in 2 colours
# The coloured rules of the authors' `color` branch (variant seps2020; docs/environments.md).
base: a2c_seps
env:
  id: crware-v0
  options: {layout: tiny, num_agents: 4, num_colours: 2, variant: seps2020}
# Pre-training data: the smallest step count at which SePS's clustering (random data, K chosen) recovered
# the colours for 5 of 5 seeds (1 of 5 seeds at 16,000; benchmarks/seps_pretrain_steps.py, docs/seps.md).
seps:
  pretrain_steps: 32000
train:
  total_steps: null
  total_updates: 125000
