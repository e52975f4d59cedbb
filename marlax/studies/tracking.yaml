# Predators tracking prey: SAC and PPO, shared vs independent policies, scripted vs learning prey, reward shaping, partial observability (UAV swarm-tracking paper)
description: >-
  The studies of "multi-agent reinforcement learning for UAV swarm tracking" (sections 4-5) on its
  simple_tag setting (preset tracking_world: 4 predators, 2 prey, no obstacles, 100-step episodes,
  two forces in [-1, 1] as actions, each predator paid for its own captures, Eq. 3; 64x64 networks,
  gamma 0.95). Cooperative: the prey act uniformly at random (scripted, env.options.scripted) and the
  learner trains the predators, with one shared parameter set or independent ones, SAC and PPO.
  Cooperative-competitive: predators and prey are two teams, each with its own learner and reward
  (algo.name=teams), shared or independent within each team. Reward shaping on shared SAC against
  random prey: none, Eq. 4 (pursuit) and Eq. 4 + Eq. 5 (spread, against clumping). Partial
  observability on shared SAC: entities beyond a radius of 0.5 and 0.3 of the arena's side zeroed.
  Returns in the tables are the predators' (the prey's are the cooperative-competitive task's own
  column, return_prey); the world metrics are the tracking paper's: prey_covered (share of time a prey
  is within capture distance of some predator), predator_spread and clumping_rate (share of episodes
  clumped on one prey while the other is uncovered for more than half of the steps). The paper's SAC
  settings beyond gamma are not given (presets sac_tracking, sac_tracking_teams say what we chose). The
  quick budget trains 3 seeds for far fewer steps and leaves out PPO in the competitive task (budgets).
# The paper's figures show single runs; 5 seeds are our choice.
seeds: 5
quick_minutes: 40
tasks:
  coop: {title: "Cooperative, SAC: 4 predators learn, 2 prey act at random"}
  coop-ppo: {title: "Cooperative, PPO: 4 predators learn, 2 prey act at random"}
  shaping: {title: "Reward shaping (shared SAC, random prey)"}
  radius: {title: "Partial observability (shared SAC, random prey)"}
  comp: {title: "Cooperative-competitive: predators and prey learn, one team each"}
runs:
  - task: coop
    method: SAC
    preset: sac_tracking
    grid: {sharing.scheme: [full, none]}
    names: &names
      sharing.scheme: {full: shared, none: independent}
  - task: coop-ppo
    method: PPO
    preset: ppo_tracking
    overrides: ["env.options.scripted=[4, 5]", env.options.script=random]
    grid: {sharing.scheme: [full, none]}
    names: *names
  - {task: shaping, method: SAC shared Eq4, preset: sac_tracking, overrides: ["env.options.shaping=[pursuit]"]}
  - {task: shaping, method: SAC shared Eq4+Eq5, preset: sac_tracking,
     overrides: ["env.options.shaping=[pursuit, spread]"]}
  - {task: radius, method: SAC shared r=0.5, preset: sac_tracking, overrides: [env.options.obs_radius=0.5]}
  - {task: radius, method: SAC shared r=0.3, preset: sac_tracking, overrides: [env.options.obs_radius=0.3]}
  - task: comp
    method: SAC
    preset: sac_tracking_teams
    grid: {sharing.scheme: [full, none]}
    names: *names
  - task: comp
    method: PPO
    preset: ppo_tracking_teams
    grid: {sharing.scheme: [full, none]}
    names: *names
# Sampled actions (the stochastic policies as they train); 20 episodes per evaluation and seed.
evaluation: {episodes: 20, greedy: false, periodic: 10}
budgets:
  # The paper trains for about 1M steps per run (its figures' axes); 5 seeds.
  full:
    seeds: 5
    overrides: [train.total_steps=1000000]
  # Fits a 2-core CPU in 40 minutes: 3 seeds; SAC 60k environment steps per seed (7,500 gradient steps
  # per team); PPO 160k (100 updates of 1,600 steps); the competitive task with SAC only; 5 periodic
  # evaluations of 10 episodes.
  quick:
    seeds: 3
    only: [coop, coop-ppo, shaping, radius, comp-sac-shared, comp-sac-independent]
    tasks:
      coop: [train.total_steps=60000]
      coop-ppo: [train.total_steps=160000]
      shaping: [train.total_steps=60000]
      radius: [train.total_steps=60000]
      comp: [train.total_steps=60000]
    evaluation: {episodes: 10, periodic: 5}
  # What a 2-core CPU trains in about two hours, from the quick budget's measured rates (3 seeds: SAC
  # about 1,800 env steps/s, PPO about 16,000): every run, 400k environment steps per seed (6.7x the
  # quick budget's SAC) and the cooperative PPO runs at the paper's 1M (a budget sets steps per task,
  # so the competitive task's PPO trains as long as its SAC); 3 seeds; 10 periodic evaluations of 20
  # episodes.
  cpu:
    description: >-
      every run at 400k environment steps per seed, the cooperative PPO runs at the paper's 1M, 3
      seeds; about two hours on a 2-core CPU
    seeds: 3
    # One metrics row per 25 updates: SAC's 50,000 updates per seed would make the committed
    # report's metrics about 40 MB.
    overrides: [train.total_steps=400000, train.log_every=25]
    tasks:
      coop-ppo: [train.total_steps=1000000]
    evaluation: {episodes: 20, periodic: 10}
report:
  tables:
    - title: "Evaluation return (sampled actions; predators, or predators + prey in comp)"
      metrics: [final_return, max_return, random_return]
    - title: "Each team's final return (cooperative-competitive)"
      metrics: ["world:return_predators", "world:return_prey"]
      tasks: [comp]
    - title: "Tracking metrics (final evaluation)"
      metrics: ["world:prey_covered", "world:predator_spread", "world:clumping_rate", "world:catches"]
  curves: eval
  training:
    - title: "Episode return during training (Figures 3-6)"
      metrics: [episode_return]
    - title: "Actor losses during training"
      metrics: [actor_loss, policy_loss, predators_actor_loss, predators_policy_loss]
    - title: "The two teams' training returns (Figures 11-13)"
      metrics: [predators_episode_return, prey_episode_return]
      tasks: [comp]
  episodes:
    - {task: coop, method: SAC shared, title: "Shared SAC predators against random prey"}
  claims:
    - claim: "Shared SAC predators earn far more than uniformly random predators against the same random prey"
      checks:
        - {below: [coop, SAC shared], than: [coop, SAC shared], metric: random_return, than_metric: final_return}
    - claim: "Cooperatively, a shared policy does much better than independent ones (section 5.1)"
      checks:
        - {below: [coop, SAC independent], than: [coop, SAC shared], metric: final_return}
        - {below: [coop-ppo, PPO independent], than: [coop-ppo, PPO shared], metric: final_return}
    - claim: "Competitively, shared and independent predators differ trivially (section 5.2)"
      checks:
        - {at_least: [comp, SAC shared], than: [comp, SAC independent], metric: "world:return_predators"}
        - {at_least: [comp, SAC independent], than: [comp, SAC shared], metric: "world:return_predators"}
    - claim: "With an observation radius of 0.5 the predators still learn, with 0.3 they do not (section 5.4)"
      checks:
        - {below: [radius, SAC shared r=0.3], than: [radius, SAC shared r=0.5], metric: final_return}
        - {below: [radius, SAC shared r=0.5], than: [radius, SAC shared r=0.5], metric: random_return,
           than_metric: final_return}
    - claim: "Without Eq. 5 the predators clump on one prey; Eq. 5 reduces clumping (section 5.3)"
      checks:
        - {below: [shaping, SAC shared Eq4+Eq5], than: [shaping, SAC shared Eq4], metric: "world:clumping_rate"}
# Measured with short runs (3 seeds, 60,000 SAC and 48,000 PPO steps per seed, 10 evaluation episodes) of
# sac_tracking and ppo_tracking with scripted prey on this project's 2-core Xeon under load 4-8: 4,078 and
# 17,821 env steps per second of all seeds (training only; rounded down below for the evaluations),
# compilation 16 s from a warm cache (about 75 s cold). The teams run two SAC learners per update (half
# the rate); the other SAC runs are taken as coop-sac-shared. Quick estimate: about 22 minutes. The whole
# quick budget then ran in 15 min 3 s on the same machine (compile cache warm from these short runs; another
# study running beside it).
reference:
  machine: a 2-core Intel Xeon under load 4-8 (two XLA devices)
  compile_seconds: 75
  steps_per_second:
    coop-sac-shared: 3600
    coop-sac-independent: 3600
    coop-ppo-ppo-shared: 15000
    coop-ppo-ppo-independent: 15000
    shaping-sac-shared-eq4: 3600
    shaping-sac-shared-eq4pluseq5: 3600
    radius-sac-shared-r-0.5: 3600
    radius-sac-shared-r-0.3: 3600
    comp-sac-shared: 1800
    comp-sac-independent: 1800
