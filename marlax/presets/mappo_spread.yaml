# MAPPO (centralised critic, value normalisation) with full sharing on simple_spread (3 agents)
env:
  id: simple_spread-v3
algo:
  name: ppo
  critic: centralised
  normalize_values: true
sharing:
  scheme: full
