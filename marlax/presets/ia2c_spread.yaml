# IA2C with the SePS paper's A2C settings (8 envs, 5-step returns) and full sharing on simple_spread
base: a2c_seps
env:
  id: simple_spread-v3
train:
  total_steps: 2000000
