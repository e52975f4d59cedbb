# C-RWARE of the SePS paper: medium warehouse, 16 agents in 2 colours
base: a2c_seps
env:
  id: crware-v0
  options: {layout: medium, num_agents: 16, num_colours: 2}
