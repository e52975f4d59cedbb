# SePS BPS (4): blind particle spread, 30 agents in 5 colours of unequal size; A2C of the paper, full sharing
base: a2c_seps
env:
  id: bps-v0
  options: {groups: [3, 3, 3, 12, 9]}
sharing:
  scheme: full
