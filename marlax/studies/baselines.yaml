# IPPO and MAPPO, each with NoPS and FuPS, on simple_spread (3 agents) and LBF 8x8-2p-3f
description: >-
  IPPO and MAPPO, each without parameter sharing (NoPS) and with full sharing (FuPS), on
  simple_spread with 3 agents and level-based foraging 8x8-2p-3f: the parameter-sharing comparison
  of the EPyMARL benchmark (Papoudakis et al., 2021) for its two on-policy actor-critic learners.
seeds: 3
quick_minutes: 20
tasks:
  spread: {title: "simple_spread, 3 agents"}
  lbf: {title: "LBF 8x8-2p-3f"}
runs:
  - {task: spread, method: IPPO, preset: ippo_spread, grid: {sharing.scheme: [none, full]},
     names: {sharing.scheme: {none: NoPS, full: FuPS}}}
  - {task: spread, method: MAPPO, preset: mappo_spread, grid: {sharing.scheme: [none, full]},
     names: {sharing.scheme: {none: NoPS, full: FuPS}}}
  - {task: lbf, method: IPPO, preset: ippo_lbf_8x8_2p_3f, grid: {sharing.scheme: [none, full]},
     names: {sharing.scheme: {none: NoPS, full: FuPS}}}
  # MAPPO on LBF: the LBF preset's learner with a centralised critic.
  - {task: lbf, method: MAPPO, preset: ippo_lbf_8x8_2p_3f, overrides: [algo.critic=centralised],
     grid: {sharing.scheme: [none, full]}, names: {sharing.scheme: {none: NoPS, full: FuPS}}}
# The EPyMARL benchmark's protocol: greedy actions, 100 episodes per evaluation, 41 evaluations
# over training (40 periodic ones and the final one).
evaluation: {episodes: 100, greedy: true, periodic: 40}
budgets:
  # The paper's budget: 20M environment steps per seed for on-policy learners, 10 seeds.
  full:
    seeds: 10
    overrides: [train.total_steps=20000000]
  # Fits a 2-core CPU in under 20 minutes (about 16 on the loaded reference machine below): 3 seeds,
  # 1M steps per seed on simple_spread and 500k on LBF, 10 periodic evaluations.
  quick:
    seeds: 3
    tasks:
      spread: [train.total_steps=1000000]
      lbf: [train.total_steps=500000]
    evaluation: {periodic: 10}
# Measured with the quick budget's settings at 300k steps per seed (3 seeds, 10 periodic evaluations of
# 100 episodes) on this project's 2-core Xeon with one XLA device, while other jobs kept its load at
# 5-9: rates are env steps per second of all seeds, evaluation included; the LBF MAPPO runs (not
# measured) take the mean of their task's. Quick estimate from these: about 16 minutes.
reference:
  machine: a 2-core Intel Xeon under load (one XLA device)
  compile_seconds: 25
  steps_per_second:
    spread-ippo-nops: 18300
    spread-ippo-fups: 25200
    spread-mappo-nops: 18600
    spread-mappo-fups: 20500
    lbf-ippo-nops: 34000
    lbf-ippo-fups: 35600
report:
  tables:
    - title: Evaluation return (greedy, 100 episodes per seed)
      metrics: [final_return, max_return, auc]
  curves: eval
