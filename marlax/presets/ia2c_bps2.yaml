# SePS BPS (2): blind particle spread, 30 agents in 3 colours; A2C of the paper, full sharing
base: a2c_seps
env:
  id: bps-v0
  options: {groups: [10, 10, 10]}
sharing:
  scheme: full
