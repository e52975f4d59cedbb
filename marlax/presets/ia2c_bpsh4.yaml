# SePS BPS-h (4): per-colour observation permutation, 30 agents in 5 colours of unequal size; A2C of the paper, full sharing
base: a2c_seps
env:
  id: bps_h-v0
  options: {groups: [3, 3, 3, 12, 9]}
sharing:
  scheme: full
