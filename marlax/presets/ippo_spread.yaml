# IPPO with full parameter sharing on simple_spread (3 agents), JaxMARL's baseline settings
env:
  id: simple_spread-v3
algo:
  name: ppo
  critic: independent
sharing:
  scheme: full
