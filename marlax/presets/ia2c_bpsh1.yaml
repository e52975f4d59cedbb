# SePS BPS-h (1): per-colour observation permutation, 15 agents in 3 colours; A2C of the paper, full sharing
base: a2c_seps
env:
  id: bps_h-v0
  options: {groups: [5, 5, 5]}
sharing:
  scheme: full
