# MAPPO on JaxMARL's SMAX 3m through marlax's adapter (pip install "marlax[jaxmarl]"): 3 marines against
# 3 under SMAX's heuristic enemy, a shared reward, a centralised critic on SMAX's world state with value
# normalisation, 32 worlds x 32 steps per update, 2 minibatches, Adam 3e-3 (what learned 3m within a
# CI-sized budget: tests/interop/test_smax_learning.py); evaluation reports win_rate.
env:
  id: jaxmarl/SMAX-3m
  options:
    max_steps: 100
algo:
  name: ppo
  critic: centralised
  normalize_values: true
  num_envs: 32
  num_steps: 32
  num_minibatches: 2
  lr: 3.0e-3
sharing:
  scheme: full
train:
  # Counted in updates (2,000 of 1,024 steps: about 2M steps per seed), as the MAST study's budgets are.
  total_steps: null
  total_updates: 2000
