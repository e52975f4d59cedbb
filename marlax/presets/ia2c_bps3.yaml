# SePS BPS (3): blind particle spread, 30 agents in 5 colours; A2C of the paper, full sharing
base: a2c_seps
env:
  id: bps-v0
  options: {groups: [6, 6, 6, 6, 6]}
sharing:
  scheme: full
