# BMRL on football: MAST, MAT and MAPPO on four academy scenarios; the backward curriculum's variants on a full match; the curriculum on a sparse LBF task
description: >-
  The BMRL paper's experiments on marlax's football world (football-v0, shaped after Google Research
  Football; the real GRF plays about 250 steps/s here, so no study can train in it). Table 2
  analogue: MAST, MAT and MAPPO (MLPs, centralised critic), all PPO with full sharing and forward
  learning only, on academy pass-and-shoot with keeper, 3 vs 1 with keeper, 5 vs 2 with keeper and
  2 vs 3 with keeper (the last two are the paper's own; football-v0's layouts are in
  docs/environments.md), scored by the paper's goal score (+1 a goal, -1 one conceded, per
  episode). Table 3 analogue on a full match against the hard built-in AI: BMRL (MAST, the section
  4.3 shaping, the backward curriculum from 3 demonstrations of the built-in AI), BMRL-MAT,
  BMRL-MAP (MAPPO), BMRL-DRS (no shaping) and forward-only MAST with shaping; win rate, goal score
  and the curriculum's dist2goal (Figures 5-7). The match is 11 vs 11 (3,000 steps) in the full
  budget and 5 vs 5 cut to 400 steps in the others, whose cost per step 11 vs 11 would exceed.
  Evaluation always starts from the world's own kick-off or academy start. The same curriculum on a
  second world, LBF 20x20 with two agents that must load one food together within 50 steps
  (demonstrations by the collect script), where forward IPPO rarely finds the reward: the method is
  not football's alone.
# The paper averages with Gaussian smoothing over an unstated number of seeds; 3 is our choice.
seeds: 3
quick_minutes: 45
tasks:
  ps: {title: "Academy pass and shoot with keeper (2 agents)"}
  3v1: {title: "Academy 3 vs 1 with keeper (3 agents)"}
  5v2: {title: "Academy 5 vs 2 with keeper (5 agents; the paper's scenario)"}
  2v3: {title: "Academy 2 vs 3 with keeper (2 agents; the paper's scenario)"}
  match11: {title: "11 vs 11 hard stochastic, 3,000 steps (10 agents)"}
  match5: {title: "5 vs 5 against the hard built-in AI, cut to 400 steps (4 agents)"}
  lbf: {title: "LBF 20x20, 2 agents, one food both must load, 50 steps"}
# Table 2: forward learning with GRF's scoring and checkpoint rewards, as MAPPO trains on GRF.
# MAPPO: 2x128 MLPs and a centralised critic on the global state (the MAPPO paper's GRF networks);
# MAST: d = 64, 4 heads, k = 4 seeds, its own invariant critic; MAT: one block of d = 64 and one
# head (MAT's SMAC settings). Every network is PPO with the preset's rollouts (32 x 100 steps).
# Shared settings are anchors; nested override lists are flattened.
x-settings:
  - &mast [network.kind=mast]
  - &mat [network.kind=mat, algo.name=mat]
  - &mappo [network.kind=mlp, algo.critic=centralised, "network.actor_hidden=[128, 128]",
            "network.critic_hidden=[128, 128]"]
  # The section 4.3 terms as world options (football/shaping.py).
  - &shaping ["env.options.shaping=[possession, score, out, passes, yellow, position]"]
  # The curriculum from 3 episodes of the built-in AI playing our side, recorded by each run when it
  # starts (the same for every seed; the paper's dataset is 3 episodes). A recording stops at its
  # first goal; the level counts steps back from it and rises by 10 steps once 70% of 32 episodes
  # started at it score (the paper gives no rule: ours).
  - &backward [curriculum.demos=script, curriculum.episodes=3, curriculum.level_step=10,
               curriculum.min_episodes=32, curriculum.threshold=0.7]
  - &ps [env.options.scenario=academy_pass_and_shoot_with_keeper]
  - &3v1 [env.options.scenario=academy_3_vs_1_with_keeper]
  - &5v2 [env.options.scenario=academy_5_vs_2_with_keeper]
  - &2v3 [env.options.scenario=academy_2_vs_3_with_keeper]
  # Matches: scoring only (no checkpoints: the paper's match reward is the score).
  - &match11 [env.options.scenario=11_vs_11_hard_stochastic, env.options.rewards=scoring]
  - &match5 [env.options.scenario=5_vs_5, env.options.max_steps=400, env.options.rewards=scoring]
  # The second world: IPPO with a feed-forward actor (the LBF preset's learner, discount 0.95); the
  # curriculum from 64 episodes of the collect script, the level rising by one step once 70% of 64
  # episodes started at it load the food.
  - &lbf ["env.options={size: 20, num_agents: 2, num_food: 1, force_coop: true, max_steps: 50}",
          algo.gamma=0.95, network.actor_gru=0]
runs:
  - {task: ps, method: MAST, preset: ppo_football_bmrl, overrides: [*ps, *mast]}
  - {task: ps, method: MAT, preset: ppo_football_bmrl, overrides: [*ps, *mat]}
  - {task: ps, method: MAPPO, preset: ppo_football_bmrl, overrides: [*ps, *mappo]}
  - {task: 3v1, method: MAST, preset: ppo_football_bmrl, overrides: [*3v1, *mast]}
  - {task: 3v1, method: MAT, preset: ppo_football_bmrl, overrides: [*3v1, *mat]}
  - {task: 3v1, method: MAPPO, preset: ppo_football_bmrl, overrides: [*3v1, *mappo]}
  - {task: 5v2, method: MAST, preset: ppo_football_bmrl, overrides: [*5v2, *mast]}
  - {task: 5v2, method: MAT, preset: ppo_football_bmrl, overrides: [*5v2, *mat]}
  - {task: 5v2, method: MAPPO, preset: ppo_football_bmrl, overrides: [*5v2, *mappo]}
  - {task: 2v3, method: MAST, preset: ppo_football_bmrl, overrides: [*2v3, *mast]}
  - {task: 2v3, method: MAT, preset: ppo_football_bmrl, overrides: [*2v3, *mat]}
  - {task: 2v3, method: MAPPO, preset: ppo_football_bmrl, overrides: [*2v3, *mappo]}
  - {task: match11, method: BMRL, preset: ppo_football_bmrl, overrides: [*match11, *mast, *shaping, *backward]}
  - {task: match11, method: BMRL-MAT, preset: ppo_football_bmrl, overrides: [*match11, *mat, *shaping, *backward]}
  - {task: match11, method: BMRL-MAP, preset: ppo_football_bmrl, overrides: [*match11, *mappo, *shaping, *backward]}
  - {task: match11, method: BMRL-DRS, preset: ppo_football_bmrl, overrides: [*match11, *mast, *backward]}
  - {task: match11, method: Forward, preset: ppo_football_bmrl, overrides: [*match11, *mast, *shaping]}
  - {task: match5, method: BMRL, preset: ppo_football_bmrl, overrides: [*match5, *mast, *shaping, *backward]}
  - {task: match5, method: BMRL-MAT, preset: ppo_football_bmrl, overrides: [*match5, *mat, *shaping, *backward]}
  - {task: match5, method: BMRL-MAP, preset: ppo_football_bmrl, overrides: [*match5, *mappo, *shaping, *backward]}
  - {task: match5, method: BMRL-DRS, preset: ppo_football_bmrl, overrides: [*match5, *mast, *backward]}
  - {task: match5, method: Forward, preset: ppo_football_bmrl, overrides: [*match5, *mast, *shaping]}
  - {task: lbf, method: Forward, preset: ippo_lbf_8x8_2p_3f, overrides: [*lbf]}
  - task: lbf
    method: Backward
    preset: ippo_lbf_8x8_2p_3f
    overrides: [*lbf, curriculum.demos=script, curriculum.episodes=64, curriculum.threshold=0.7,
                curriculum.min_episodes=64]
# Sampled actions, 32 episodes per evaluation and seed, from the world's own starts.
evaluation: {episodes: 32, greedy: false, periodic: 10}
budgets:
  # The paper's step counts (Table 2) and a long match run; 5 seeds.
  full:
    seeds: 5
    only: [ps, 3v1, 5v2, 2v3, match11, lbf]
    tasks:
      ps: [train.total_steps=2000000]
      3v1: [train.total_steps=3000000]
      5v2: [train.total_steps=1500000]
      2v3: [train.total_steps=3000000]
      match11: [train.total_steps=20000000]
      lbf: [train.total_steps=200000]
  # Under 45 minutes on a 2-core CPU: 3 seeds; 3 vs 1 only of the academies, 5 vs 5 as the match,
  # and LBF. At MAST's cost per step here the football runs are far too short to learn the academy
  # or to score from a kick-off: the quick budget shows the curriculum at work (its level, forward
  # share and dist2goal in the training figures) and the LBF contrast; its football claims are not
  # evidence either way.
  quick:
    seeds: 3
    only: [3v1, match5, lbf]
    evaluation: {episodes: 16, periodic: 4}
    tasks:
      3v1: [train.total_steps=64000]
      match5: [train.total_steps=64000]
      lbf: [train.total_steps=200000]
  cpu:
    description: >-
      what a 2-core CPU trains in about two hours: the four academies at 120k-160k steps per seed
      (the paper's 1.5M-3M) and the 5 vs 5 match at 250k, 3 seeds
    seeds: 3
    only: [ps, 3v1, 5v2, 2v3, match5, lbf]
    tasks:
      ps: [train.total_steps=160000]
      3v1: [train.total_steps=160000]
      5v2: [train.total_steps=120000]
      2v3: [train.total_steps=160000]
      match5: [train.total_steps=250000]
      lbf: [train.total_steps=200000]
report:
  tables:
    - title: "Table 2 analogue: goal score per episode (+1 scored, -1 conceded), final evaluation, mean ± std"
      metrics: [world:goal_score]
      tasks: &football [ps, 3v1, 5v2, 2v3, match11, match5]
    - title: Win rate and goal rate (final evaluation)
      metrics: [world:win_rate, world:goal_rate]
      tasks: *football
    - title: Evaluation return (the training reward, shaped where the method shapes)
      metrics: [final_return, max_return, auc]
  curves: eval
  # Figures 5-6: the goal score and win rate of the evaluations over training.
  eval_curves: ["world:goal_score", "world:win_rate"]
  training:
    - title: "The curriculum's level (steps back from a demonstration's goal)"
      metrics: [curriculum_level]
      tasks: &curricula [match11, match5, lbf]
    - title: "Share of episodes started by a normal reset, and success of those started from demonstrations"
      metrics: [forward_share, backward_success]
      tasks: *curricula
    - title: "dist2goal: the start states' mean distance to the goal (Figure 7)"
      metrics: [dist2goal]
      tasks: *curricula
  step_times:
    title: "Wall time per environment step"
  claims:
    - claim: "Forward-only learning does not score in the full match where BMRL does (goal score, section 5.1)"
      checks:
        - {below: [match11, Forward], than: [match11, BMRL], metric: "world:goal_score"}
        - {below: [match5, Forward], than: [match5, BMRL], metric: "world:goal_score"}
    - claim: "On a second world (sparse LBF) the curriculum learns where forward learning does not"
      checks:
        - {below: [lbf, Forward], than: [lbf, Backward], metric: final_return}
    - claim: "BMRL with MAST learns faster than BMRL-MAT and BMRL-MAP (area under the evaluation return curve, all three shaped alike; Figure 5)"
      checks:
        - {at_least: [match11, BMRL], than: [match11, BMRL-MAT], metric: auc}
        - {at_least: [match11, BMRL], than: [match11, BMRL-MAP], metric: auc}
        - {at_least: [match5, BMRL], than: [match5, BMRL-MAT], metric: auc}
        - {at_least: [match5, BMRL], than: [match5, BMRL-MAP], metric: auc}
    - claim: "Shaping matters: BMRL reaches at least BMRL-DRS's goal score (Figure 6)"
      checks:
        - {at_least: [match11, BMRL], than: [match11, BMRL-DRS], metric: "world:goal_score"}
        - {at_least: [match5, BMRL], than: [match5, BMRL-DRS], metric: "world:goal_score"}
    - claim: "MAST scores best on the academy scenarios (Table 2: best in three of four)"
      checks:
        - {best: MAST, metric: "world:goal_score", tasks: [ps, 3v1, 5v2, 2v3]}
# Env steps per second of each run (its 3 seeds together, evaluation included, compilation not),
# from the quick budget on a 2-core AMD EPYC at load 2 (27 min in all; compilation 24-65 s, median
# 45). Not measured there, set from them: pass-and-shoot and 2 vs 3 (2 agents) at 3 vs 1's rates,
# 5 vs 2 (5 agents) at 3/5 of them, 11 vs 11 (10 agents, 23 players against 10) at a sixth of
# 5 vs 5's.
reference:
  machine: a 2-core AMD EPYC at load 2 (one XLA device)
  compile_seconds: 45
  steps_per_second:
    ps-mast: 1346
    ps-mat: 1669
    ps-mappo: 5552
    3v1-mast: 1346
    3v1-mat: 1669
    3v1-mappo: 5552
    5v2-mast: 800
    5v2-mat: 1000
    5v2-mappo: 3300
    2v3-mast: 1346
    2v3-mat: 1669
    2v3-mappo: 5552
    match11-bmrl: 170
    match11-bmrl-mat: 200
    match11-bmrl-map: 490
    match11-bmrl-drs: 150
    match11-forward: 145
    match5-bmrl: 1012
    match5-bmrl-mat: 1174
    match5-bmrl-map: 2930
    match5-bmrl-drs: 905
    match5-forward: 859
    lbf-forward: 37141
    lbf-backward: 21533
