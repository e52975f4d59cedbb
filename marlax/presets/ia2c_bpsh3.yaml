# SePS BPS-h (3): per-colour observation permutation, 30 agents in 5 colours; A2C of the paper, full sharing
base: a2c_seps
env:
  id: bps_h-v0
  options: {groups: [6, 6, 6, 6, 6]}
sharing:
  scheme: full
