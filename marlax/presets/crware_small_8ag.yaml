# C-RWARE of the SePS paper: small warehouse, 8 agents in 2 colours
base: a2c_seps
env:
  id: crware-v0
  options: {layout: small, num_agents: 8, num_colours: 2}
