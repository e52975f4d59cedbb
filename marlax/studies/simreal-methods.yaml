# Centralised Q-learning, hysteretic Q-learning and MAAC with linear functions on the two-robot base/goal grid (sim-to-real paper, Figure 3)
description: >-
  The three linear multi-agent methods of "simulation based learning for a multi-agent system
  acting in a physical environment" (Section 2.2) on its 30 x 30 grid task: two robots leave their
  bases for the two goals without colliding (-100 and the end on a collision, +10 and the end when
  each goal has its robot, -1 per step). 1000 episodes per method and seed with Table 2's settings;
  the training episode reward per 100 episodes (mean and std) as in the paper's Figure 3.
seeds: 10
quick_minutes: 40
tasks:
  grid: {title: "base/goal grid 30 x 30, two robots"}
runs:
  - {task: grid, method: MAAC, preset: maac_base_goal}
  - {task: grid, method: hysteretic Q, preset: hysteretic_q_base_goal}
  - {task: grid, method: centralised Q, preset: central_q_base_goal}
# The world and the greedy policies are deterministic, so 10 greedy episodes per evaluation say all there
# is; 10 evaluations during training (every 100 episodes) give the best and average evaluation returns.
evaluation: {episodes: 10, greedy: true, periodic: 10}
budgets:
  # The paper's length: 1000 episodes per seed (the presets' 100000 steps budget, 100 per episode); the
  # paper shows one run per method, 10 seeds here give the spread between runs as well.
  full:
    seeds: 10
  # The same 1000 episodes per seed with 3 seeds instead of 10.
  quick:
    seeds: 3
report:
  tables:
    - title: Greedy evaluation return (10 episodes per seed, sum over both robots)
      metrics: [final_return, max_return, auc]
    - title: World metrics (final greedy evaluation)
      metrics: [world]
  curves: train
  # Figure 3: the team's episode reward (the paper's sum of rewards, one robot's share) per 100 episodes.
  blocks: {updates: 100, metric: team_return, unit: episodes}
  claims:
    - claim: "MAAC solves the task with the best performance (Section 2.2, Figure 3)"
      checks:
        - {best: MAAC, metric: final_return}
        - {below: [grid, MAAC], than: [grid, MAAC], metric: random_return, than_metric: final_return}
    - claim: "Hysteretic Q-learning shows good performance: above the uniform random policy (Figure 3)"
      checks:
        - {below: [grid, hysteretic Q], than: [grid, hysteretic Q], metric: random_return, than_metric: final_return}
    - claim: "Centralised Q-learning learns more slowly than hysteretic Q-learning (Figure 3)"
      checks:
        - {below: [grid, centralised Q], than: [grid, hysteretic Q], metric: auc}
# Measured by running the quick budget (3 seeds x 1000 episodes per method, 10 periodic evaluations) on this
# project's 2-core Xeon while other jobs kept its load at 8-12: 23, 14 and 17 s per run, first-run imports
# included. Steps are the budgeted ones (100 per episode; episodes end sooner, see docs/learners_linear.md).
# Quick estimate from these: about 1 minute; the full budget (10 seeds) about 2.
reference:
  machine: a 2-core Intel Xeon under load 8-12 (two XLA devices)
  compile_seconds: 10
  steps_per_second:
    grid-maac: 23000
    grid-hysteretic-q: 85000
    grid-centralised-q: 41000
