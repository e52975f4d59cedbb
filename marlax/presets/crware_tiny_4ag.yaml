# C-RWARE of the SePS paper: tiny warehouse, 4 agents in 2 colours
base: a2c_seps
env:
  id: crware-v0
  options: {layout: tiny, num_agents: 4, num_colours: 2}
