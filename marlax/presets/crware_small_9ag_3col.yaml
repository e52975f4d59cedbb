# C-RWARE of the SePS paper (its cluster-count study): 9 agents in 3 colours, small warehouse
base: a2c_seps
env:
  id: crware-v0
  options: {layout: small, num_agents: 9, num_colours: 3}
