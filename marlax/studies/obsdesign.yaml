# Observation design and control on simple_spread (frames x control, MLP vs GNN vs EGNN vs E2GN2) and PPO on area coverage
description: >-
  The studies of the observation-and-policy-design paper (sections 5-6, Appendix A) that marlax can
  express as runs. simple_spread (3 agents) with the paper's Table 1 PPO settings for 1M steps:
  absolute against relative coordinates (env.options.obs_frame) under decentralised control (own
  observation, independent critic), centralised control (env.options.control=centralised: actor and
  critic read the global state and a one-hot id, the reading docs/observations.md gives of the paper)
  and, beside them, centralised training with decentralised execution (algo.critic=centralised, the
  other reading); and the MLP against GNN, EGNN and E2GN2 under decentralised and centralised control.
  Area coverage, 5x5, 3 agents, one fixed map: PPO with 2x64 networks, rollouts of 500 steps in 10
  environments (Appendix A.2), its return, coverage and steps to full coverage (the episode limit
  for an episode that does not cover the map); in the full and cpu budgets only, the same on a 12x12 fixed map
  (map_seed 0 standing in for the paper's unpublished one) and randomised 5x5 maps with the raw map
  observation against the egocentric crop with the learnable cell embedding. Figure 5 is the
  report's Episodes section: one episode of each fixed-map run's best seed (greedy on 5x5, sampled on 12x12) as an animation beside its
  trajectories (paths over the covered tiles) and the tiles tinted by the agent first on each (the
  12x12 division of labour). The randomised maps train on a pool of 100 maps and evaluate on 100
  others held out (env.options.map_pool, train.eval_options: heldout_maps), coverage on unseen maps.
  Not expressed: the paper's Figures 2-3 (training returns) are drawn from periodic evaluations
  instead; the paper's "about 15 steps to full coverage" is a number in the world-metrics table
  (steps to cover), not a checked claim, as no claim kind compares a run with a constant. Decentralised agents of simple_spread still
  see the other agents' relative positions (the world is fully observable); only their velocities are
  the centralised observation's extra information. The quick
  budget trains 3 seeds for fewer steps (the graph networks only 10 updates, too few for their
  claims to mean anything) and leaves out the CTDE arm, the network kinds under centralised control and
  the randomised maps (see budgets).
# The paper does not say how many seeds its curves average; 5 is our choice.
seeds: 5
quick_minutes: 40
tasks:
  spread: {title: "simple_spread, 3 agents (Table 1 PPO): frames and control"}
  spread-nets: {title: "simple_spread, 3 agents (Table 1 PPO): network kinds"}
  coverage: {title: "Area coverage 5x5, 3 agents, fixed map"}
  coverage-12x12: {title: "Area coverage 12x12, 3 agents, fixed map (map_seed 0)"}
  coverage-random: {title: "Area coverage 5x5, 3 agents, randomised maps"}
# Table 1 mapped onto marlax's PPO: train batch 2000 = num_envs x num_steps (20 environments x 100 steps,
# 4 episodes of 25 steps each, per update and seed); mini-batch 1000 = num_minibatches 2 (a minibatch is
# 1,000 environment steps, each with the 3 agents' samples); 10 SGD iterations = update_epochs 10 (passes
# over the batch); lr 3e-5 held constant (anneal_lr false: the table gives one rate); clip 0.2, gamma 0.99
# and GAE lambda 0.95 are marlax's defaults, repeated so the runs do not depend on them. The table is
# silent on the entropy bonus, value loss and gradient clip: marlax's defaults (0.01, 0.5, 0.5). marlax
# clips the value update with the same 0.2. 1M steps at 2,000 per update = 500 updates.
runs:
  # The MLP under both control paradigms and both frames (Figure 2 and section 6.2).
  - task: spread
    method: MLP
    preset: ippo_spread
    overrides: &table1 [algo.num_envs=20, algo.num_steps=100, algo.num_minibatches=2, algo.update_epochs=10,
                        algo.lr=3e-5, algo.anneal_lr=false, algo.clip_eps=0.2, algo.gamma=0.99,
                        algo.gae_lambda=0.95, algo.critic=independent]
    grid: {env.options.control: [decentralised, centralised], env.options.obs_frame: [absolute, relative]}
    names: &names
      env.options.control: {decentralised: dec, centralised: cen}
      env.options.obs_frame: {absolute: abs, relative: rel}
      network.kind: {mlp: MLP, gnn: GNN, egnn: EGNN, e2gn2: E2GN2}
  # The other reading of "centralised": decentralised actors, a critic on the global state (CTDE).
  - task: spread
    method: MLP CTDE
    preset: ippo_spread
    overrides: [algo.num_envs=20, algo.num_steps=100, algo.num_minibatches=2, algo.update_epochs=10,
                algo.lr=3e-5, algo.anneal_lr=false, algo.clip_eps=0.2, algo.gamma=0.99, algo.gae_lambda=0.95,
                algo.critic=centralised]
    grid: {env.options.obs_frame: [absolute, relative]}
    names: *names
  # The network kinds (Figure 3) in the world's own relative frame, a task of their own so that the quick
  # budget can train the graph networks (tens of times the MLP's cost per step) for fewer steps than the
  # frames-and-control task; its MLP runs repeat that task's relative ones at the same length. GNN's agent
  # nodes read the agent's observation, so control=centralised reaches them; EGNN and E2GN2 read only the
  # entity graph (positions, velocities, kinds: observation_features off, which keeps them equivariant),
  # so for them the two control arms differ only in the observation the rollouts store, not in what the
  # networks see: kept because the paper runs both.
  - task: spread-nets
    preset: ippo_spread
    overrides: *table1
    grid: {network.kind: [mlp, gnn, egnn, e2gn2], env.options.control: [decentralised, centralised],
           env.options.obs_frame: [relative]}
    names: *names
  # Area coverage with the paper's PPO (preset ppo_coverage_5x5): greedy evaluation, so on the fixed map
  # with fixed starts every evaluation episode is the same one and its length is the trained policy's
  # steps to full coverage (the paper: about 15) whenever the map is covered before max_steps (100).
  - {task: coverage, method: PPO MLP raw, preset: ppo_coverage_5x5, overrides: [train.eval_greedy=true]}
  # The 12x12 fixed map (Figure 5b, preset ppo_coverage_12x12), full budget only: the same PPO, greedy.
  - {task: coverage-12x12, method: PPO MLP raw, preset: ppo_coverage_12x12, overrides: [train.eval_greedy=true]}
  # Randomised maps (every reset draws one of a pool of 100 maps and the starts): the raw world-frame map
  # against the egocentric crop (rotated so the agent faces up) with the per-cell learnable embedding
  # (Figure 6); every evaluation plays the 100 maps after the pool, never trained on (the paper's
  # "unseen maps"; its pool size is not given, 100 is our choice). Evaluation samples actions here: a
  # greedy policy can loop forever on an unfamiliar map.
  - {task: coverage-random, method: PPO MLP raw, preset: ppo_coverage_5x5,
     overrides: [env.options.random_map=true, env.options.map_pool=100, "train.eval_options={heldout_maps: true}",
                 train.eval_greedy=false]}
  - {task: coverage-random, method: PPO egocentric embedding, preset: ppo_coverage_5x5,
     overrides: [env.options.random_map=true, env.options.map_pool=100, "train.eval_options={heldout_maps: true}",
                 env.options.obs_frame=egocentric, network.kind=tile-mlp, train.eval_greedy=false]}
# simple_spread evaluates with sampled actions (the policy as it trains, closest to the paper's training
# returns); the coverage runs choose their own mode above (no greedy key here, so theirs stands).
evaluation: {episodes: 50, periodic: 20}
budgets:
  # The paper's lengths: 1M steps on simple_spread, 1,000 iterations of 5,000 steps on area coverage
  # (the presets'), 5 seeds, every run.
  full:
    seeds: 5
    tasks:
      spread: [train.total_steps=1000000]
      spread-nets: [train.total_steps=1000000]
  # Fits a 2-core CPU in 40 minutes (about 33 on the reference machine below): 3 seeds; frames and control
  # 300k steps per seed (150 updates) without the CTDE arm; the network kinds under decentralised control
  # only and for 20k steps per seed (10 updates: EGNN and E2GN2 ran at 140 env steps per second for 3
  # seeds, about 50 times slower than the MLP), which measures their cost and checks they train but is far
  # too short for the network-kind claims to mean anything; area coverage on the fixed map for 60 updates
  # (300k steps per seed); no 12x12 map and no randomised maps; 10 periodic evaluations of 20 episodes.
  quick:
    seeds: 3
    only: [spread-mlp-dec-abs, spread-mlp-dec-rel, spread-mlp-cen-abs, spread-mlp-cen-rel,
           spread-nets-mlp-dec-rel, spread-nets-gnn-dec-rel, spread-nets-egnn-dec-rel, spread-nets-e2gn2-dec-rel,
           coverage]
    tasks:
      spread: [train.total_steps=300000]
      spread-nets: [train.total_steps=20000]
      coverage: [train.total_updates=60]
    evaluation: {episodes: 20, periodic: 10}
  # What of the full budget a 2-core CPU trains in about 90 min: the simple_spread frames x
  # control runs of the MLP (CTDE arm included) at the paper's 1M steps (9,000 env steps/s for 3 seeds: about 6 min each)
  # and the area-coverage runs (measured rates for 3 seeds: 5x5 fixed 106,850 env steps/s, 12x12
  # 27,200, randomised raw 49,600, randomised egocentric tile-mlp 6,800): the fixed maps at the paper's
  # 1,000 updates of 5,000 steps, the randomised maps at 500; 3 seeds. Left to a faster machine: the
  # network kinds (the graph networks train at 140 env steps/s here, about 10 h per 1M-step run of 5
  # seeds).
  cpu:
    description: >-
      simple_spread's MLP frames x control runs (CTDE included) at 1M steps and area coverage (fixed
      5x5 and 12x12 maps, 1,000 updates; randomised maps, 500), 3 seeds; no network kinds; about 90
      min on a 2-core CPU beside another study
    seeds: 3
    only: [spread-mlp-dec-abs, spread-mlp-dec-rel, spread-mlp-cen-abs, spread-mlp-cen-rel,
           spread-mlp-ctde-abs, spread-mlp-ctde-rel, coverage, coverage-12x12, coverage-random]
    tasks:
      spread: [train.total_steps=1000000]
      coverage-random: [train.total_updates=500]
report:
  tables:
    - title: "Evaluation return (simple_spread: sampled actions, 50 episodes; coverage: see the runs)"
      metrics: [final_return, max_return, auc]
    # steps_to_cover: the steps to full coverage, the episode limit (100; 300 on 12x12) for an episode
    # that does not cover the map (docs/environments.md); length is the mean episode length. coverage and
    # success are means over the episode's steps (coverage: the average covered share during the episode;
    # success: 1 / length for a covered map), not the final coverage or a success rate.
    - title: "World metrics of the final evaluation (steps to cover: episode limit if never covered)"
      metrics: [world:steps_to_cover, world]
  curves: eval
  step_times:
    title: "Wall time per environment step (simple_spread: network kinds and control)"
    tasks: [spread-nets]
  # Figure 5: one episode of each fixed-map coverage run (the 12x12 one not in the quick budget), played
  # by the seed with the best final return (the paper draws a trained policy that covers the map; the
  # table's spread across seeds shows how often one does). 5x5: greedy, as the run evaluates. 12x12:
  # sampled actions, the policy as it trains: after 1,000 updates its greedy actions walk the agents into
  # walls for the whole episode on every seed (the world-metrics table: wall collisions, coverage), while
  # its sampled episodes score above the uniform random policy's.
  episodes:
    - {task: coverage, method: PPO MLP raw, title: "Area coverage 5x5, fixed map (Figure 5a)", greedy: true,
       seed: best}
    - {task: coverage-12x12, method: PPO MLP raw, title: "Area coverage 12x12, fixed map (Figure 5b)",
       greedy: false, seed: best}
  # The paper's findings (sections 6.1-6.2), on the final evaluation return unless said.
  claims:
    - claim: "Centralised policies significantly outperform decentralised ones under both frames (6.2)"
      checks:
        - {below: [spread, MLP dec abs], than: [spread, MLP cen abs], metric: final_return}
        - {below: [spread, MLP dec rel], than: [spread, MLP cen rel], metric: final_return}
    - claim: "Under the other reading of centralised (CTDE: decentralised actors, a critic on the global state), centralised outperforms decentralised under both frames (6.2)"
      checks:
        - {below: [spread, MLP dec abs], than: [spread, MLP CTDE abs], metric: final_return}
        - {below: [spread, MLP dec rel], than: [spread, MLP CTDE rel], metric: final_return}
    - claim: "Among decentralised agents, relative coordinates give better reward growth than absolute (area under the curve, 6.2)"
      checks:
        - {below: [spread, MLP dec abs], than: [spread, MLP dec rel], metric: auc}
    - claim: "Among decentralised agents, relative coordinates end at least as high as absolute (6.2)"
      checks:
        - {at_least: [spread, MLP dec rel], than: [spread, MLP dec abs], metric: final_return}
    - claim: "EGNN and E2GN2 do not consistently outperform the MLP (the MLP reaches their mean minus one std, 6.1)"
      checks:
        - {at_least: [spread-nets, MLP dec rel], than: [spread-nets, EGNN dec rel], metric: final_return}
        - {at_least: [spread-nets, MLP dec rel], than: [spread-nets, E2GN2 dec rel], metric: final_return}
        - {at_least: [spread-nets, MLP cen rel], than: [spread-nets, EGNN cen rel], metric: final_return}
        - {at_least: [spread-nets, MLP cen rel], than: [spread-nets, E2GN2 cen rel], metric: final_return}
    - claim: "All architectures show similar results: no graph network falls behind the MLP (6.1)"
      checks:
        - {at_least: [spread-nets, GNN dec rel], than: [spread-nets, MLP dec rel], metric: final_return}
        - {at_least: [spread-nets, EGNN dec rel], than: [spread-nets, MLP dec rel], metric: final_return}
        - {at_least: [spread-nets, E2GN2 dec rel], than: [spread-nets, MLP dec rel], metric: final_return}
        - {at_least: [spread-nets, GNN cen rel], than: [spread-nets, MLP cen rel], metric: final_return}
        - {at_least: [spread-nets, EGNN cen rel], than: [spread-nets, MLP cen rel], metric: final_return}
        - {at_least: [spread-nets, E2GN2 cen rel], than: [spread-nets, MLP cen rel], metric: final_return}
    - claim: "On randomised maps the egocentric encoding with embeddings learns better than the raw map (Figure 6)"
      checks:
        - {below: [coverage-random, PPO MLP raw], than: [coverage-random, PPO egocentric embedding], metric: auc}
# Measured with short runs of the quick budget's jobs (3 seeds; 10 updates of spread-mlp-dec-abs, 4 of
# spread-nets-egnn-dec-rel, 2 of coverage) on this project's 2-core Xeon with one XLA device while other jobs
# kept its load at 2-5: env steps per second of all seeds from start to end less compilation (these short
# runs are dominated by the final evaluation, so the MLP and coverage rates are set between that figure,
# 7,350, and the training-only one, 11,500 and 19,100). Compilation took 42 s (MLP), 71 s (EGNN) and 17 s
# (coverage). Not measured, taken from a like run: the other simple_spread MLP runs from
# spread-mlp-dec-abs, E2GN2 from EGNN, GNN at half EGNN's cost per step (benchmarks/results/networks.json:
# 44 against 95 µs per agent-step at N = 3). Quick estimate from these: about 33 minutes. The whole quick
# budget then ran in 17 min 44 s on the same machine (compile cache warm; two other studies beside it).
reference:
  machine: a 2-core Intel Xeon under load 2-5 (one XLA device)
  compile_seconds: 45
  steps_per_second:
    spread-mlp-dec-abs: 9000
    spread-mlp-dec-rel: 9000
    spread-mlp-cen-abs: 9000
    spread-mlp-cen-rel: 9000
    spread-nets-mlp-dec-rel: 9000
    spread-nets-gnn-dec-rel: 270
    spread-nets-egnn-dec-rel: 139
    spread-nets-e2gn2-dec-rel: 139
    coverage-ppo-mlp-raw: 12000
    # The full-budget coverage runs, from 20-update runs of 3 seeds on a 2-core AMD EPYC at load 1-2
    # (compilation 23-34 s): 27,188 (12x12), 49,634 (randomised raw) and 6,804 (randomised egocentric
    # tile-mlp) env steps/s, rounded down for the periodic evaluations. The cpu budget then ran in 63
    # min beside the mast study's (its coverage 5x5 run carried over from an earlier start).
    coverage-12x12-ppo-mlp-raw: 20000
    coverage-random-ppo-mlp-raw: 40000
    coverage-random-ppo-egocentric-embedding: 6000
