# SePS BPS (1): blind particle spread, 15 agents in 3 colours; A2C of the paper, full sharing
base: a2c_seps
env:
  id: bps-v0
  options: {groups: [5, 5, 5]}
sharing:
  scheme: full
