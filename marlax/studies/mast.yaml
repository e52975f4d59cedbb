# MAST against MAPPO (MLP) and the ablations MAST-I, MAST-E, MAST-N, MAST-G on BPS-h, C-RWARE and LBF with levels (BMRL paper, Table 5)
description: >-
  The multi-agent set transformer (MAST, BMRL paper section 4.1) against MAPPO with MLPs and against
  its four ablations of Tables 4-5 (MAST-I: PMA replaced by an SAB, no longer invariant; MAST-E: SABs
  replaced by MLPs, no longer equivariant; MAST-N: neither property; MAST-G: invariance by a graph
  convolution), all with PPO and full parameter sharing, on the heterogeneous worlds marlax has: BPS-h
  (1) (15 agents in 3 colours, each colour seeing a permuted observation), C-RWARE with 9 agents in 3
  colours and LBF 8x8 with 4 agents of persistent levels 1, 1, 2, 2; and, in the full budget, the
  paper's SMAC as JaxMARL's SMAX (3m, and the heterogeneous 2s3z; the jaxmarl extra), whose win rate
  (win_rate) is among the world metrics. GRF is not a marlax world and SMAX is not SMAC, so the numbers
  are not the paper's and the comparison is of its claims: MAST converges more reliably than every
  ablation, MAST-N is the worst, MAST-G improves on MAST-I. The tables report the evaluation return
  (mean ± std across seeds). BMRL's backward curriculum (the paper's other contribution) and MAT
  are the bmrl study's. The quick budget trains 3 seeds for far fewer updates and leaves SMAX out
  (see budgets).
# The paper averages with Gaussian smoothing over an unstated number of seeds; 5 is our choice.
seeds: 5
quick_minutes: 40
tasks:
  bpsh1: {title: "BPS-h (1): 15 agents, 3 colours"}
  crware9: {title: "C-RWARE: small, 9 agents, 3 colours"}
  lbf: {title: "LBF 8x8, 4 agents of levels 1, 1, 2, 2, 3 food"}
  smax3m: {title: "SMAX 3m (JaxMARL): 3 marines a side"}
  smax2s3z: {title: "SMAX 2s3z (JaxMARL): 2 stalkers and 3 zealots a side"}
# The presets are the SePS study's A2C tasks (8 environments x 5 steps, Adam 3e-4, 2x64 ReLU networks). The
# paper trains MAST with PPO "with the same hyperparameters as the original algorithm", MAPPO's, so every run
# here switches the learner to PPO with MAPPO's SMAC settings (lr 5e-4, 5 epochs, one minibatch, clip 0.2,
# GAE 0.95, value normalisation, entropy 0.01) on rollouts of 8 environments x 25 steps (200 steps per
# update; MAPPO's 400-step rollouts would make an update longer than an episode of BPS-h or LBF), with
# each loss averaged over agents (the A2C presets sum it, which with 15 agents multiplies the step size).
# MAPPO: the MLP with a centralised critic on the global state. MAST and its ablations: independent critic
# (their critic already pools every agent's observation into one team value) and the preset's 2x64 ReLU
# decoders; d = 64, 4 heads, k = 4 seeds (docs/networks.md).
runs:
  - task: bpsh1
    preset: ia2c_bpsh1
    overrides: &ppo [algo.name=ppo, algo.lr=5e-4, algo.num_envs=8, algo.num_steps=25, algo.update_epochs=5,
                     algo.num_minibatches=1, algo.clip_eps=0.2, algo.gae_lambda=0.95, algo.normalize_values=true,
                     algo.ent_coef=0.01, algo.agent_loss=mean, algo.value_loss=half_squared, sharing.scheme=full]
    grid: &mappo {algo.critic: [centralised], network.kind: [mlp]}
    names: &names
      algo.critic: {centralised: MAPPO}
      network.kind: {mlp: (MLP), mast: MAST, mast-i: MAST-I, mast-e: MAST-E, mast-n: MAST-N, mast-g: MAST-G}
  - {task: bpsh1, preset: ia2c_bpsh1, overrides: *ppo, grid: &mast {network.kind: [mast, mast-i, mast-e, mast-n, mast-g]},
     names: *names}
  - {task: crware9, preset: crware_small_9ag_3col, overrides: *ppo, grid: *mappo, names: *names}
  - {task: crware9, preset: crware_small_9ag_3col, overrides: *ppo, grid: *mast, names: *names}
  - {task: lbf, preset: lbf_levels_8x8_4ag, overrides: *ppo, grid: *mappo, names: *names}
  - {task: lbf, preset: lbf_levels_8x8_4ag, overrides: *ppo, grid: *mast, names: *names}
  # SMAX (the paper's SMAC, as JaxMARL's SMAX; needs the jaxmarl extra): the MAPPO preset's PPO (32 worlds x
  # 32 steps, Adam 3e-3, value normalisation) for every kind; win_rate is among the world metrics. Full
  # budget only.
  - {task: smax3m, preset: mappo_smax_3m, grid: *mappo, names: *names}
  - {task: smax3m, preset: mappo_smax_3m, overrides: [algo.critic=independent], grid: *mast, names: *names}
  - {task: smax2s3z, preset: mappo_smax_3m, overrides: [env.id=jaxmarl/SMAX-2s3z], grid: *mappo, names: *names}
  - {task: smax2s3z, preset: mappo_smax_3m, overrides: [env.id=jaxmarl/SMAX-2s3z, algo.critic=independent],
     grid: *mast, names: *names}
# Sampled actions, as the SePS study evaluates these worlds; 20 episodes per evaluation and seed.
evaluation: {episodes: 20, greedy: false, periodic: 20}
budgets:
  # 5M environment steps per seed, the SePS study's length on these worlds (the presets' 125,000 A2C
  # updates of 40 steps): 25,000 PPO updates of 200 steps. 5 seeds, every run.
  full:
    seeds: 5
    overrides: [train.total_updates=25000]
    # SMAX: 2,000 updates of 1,024 steps (about 2M steps per seed, the scale of the paper's SMAC curves).
    tasks:
      smax3m: [train.total_updates=2000]
      smax2s3z: [train.total_updates=2000]
  # Fits a 2-core CPU in 40 minutes (about 36 on the reference machine below): 3 seeds, 80 updates (16,000
  # steps per seed) on each task, 5 periodic evaluations of 10 episodes. MAST's attention costs 300-750 env
  # steps per second for 3 seeds here (MAPPO's MLP over 2,000), so the quick budget shows early learning
  # and the cost per step, not convergence: its claims are not evidence either way.
  quick:
    seeds: 3
    only: [bpsh1, crware9, lbf]
    overrides: [train.total_updates=80]
    evaluation: {episodes: 10, periodic: 5}
  # SMAX only, shortened to what a 2-core CPU trains in about an hour (MAST on 3m: 3,190 env
  # steps/s for 3 seeds, MAPPO's MLP 26,700): 150 updates of 1,024 steps (153,600 steps per seed), 3
  # seeds, 10 periodic evaluations. The other tasks' 5M steps per seed at MAST's 330-750 env steps/s
  # (3 seeds) would take days here.
  cpu:
    description: >-
      SMAX 3m and 2s3z only, 150 updates of 1,024 steps (153,600 per seed; the full budget's 2,000), 3
      seeds; 62 min on a 2-core CPU beside another study
    seeds: 3
    only: [smax3m, smax2s3z]
    tasks:
      smax3m: [train.total_updates=150]
      smax2s3z: [train.total_updates=150]
    evaluation: {periodic: 10}
report:
  tables:
    - title: "Table 5 analogue: final evaluation return (sampled actions, sum over agents), mean ± std"
      metrics: [final_return]
    - title: Best and average evaluation return over training
      metrics: [max_return, auc]
    - title: World metrics (final evaluation)
      metrics: [world]
  curves: eval
  step_times:
    title: "Wall time per environment step (attention over N agents against the MLP)"
  # Each claim is checked on every task; the SMAX checks run in the full and cpu budgets only.
  claims:
    - claim: "MAST converges best: best or within one std of the best on every task (Table 5)"
      checks:
        - {best: MAST, metric: final_return}
    - claim: "Missing the PMA or the SAB block hurts: MAST-I, MAST-E and MAST-N reach at most MAST's return (Table 5)"
      checks:
        - {at_least: [bpsh1, MAST], than: [bpsh1, MAST-I], metric: final_return}
        - {at_least: [bpsh1, MAST], than: [bpsh1, MAST-E], metric: final_return}
        - {at_least: [bpsh1, MAST], than: [bpsh1, MAST-N], metric: final_return}
        - {at_least: [crware9, MAST], than: [crware9, MAST-I], metric: final_return}
        - {at_least: [crware9, MAST], than: [crware9, MAST-E], metric: final_return}
        - {at_least: [crware9, MAST], than: [crware9, MAST-N], metric: final_return}
        - {at_least: [lbf, MAST], than: [lbf, MAST-I], metric: final_return}
        - {at_least: [smax3m, MAST], than: [smax3m, MAST-I], metric: final_return}
        - {at_least: [smax2s3z, MAST], than: [smax2s3z, MAST-I], metric: final_return}
        - {at_least: [lbf, MAST], than: [lbf, MAST-E], metric: final_return}
        - {at_least: [smax3m, MAST], than: [smax3m, MAST-E], metric: final_return}
        - {at_least: [smax2s3z, MAST], than: [smax2s3z, MAST-E], metric: final_return}
        - {at_least: [lbf, MAST], than: [lbf, MAST-N], metric: final_return}
        - {at_least: [smax3m, MAST], than: [smax3m, MAST-N], metric: final_return}
        - {at_least: [smax2s3z, MAST], than: [smax2s3z, MAST-N], metric: final_return}
    - claim: "MAST-N, with neither property, learns slowest (below MAST in area under the curve)"
      checks:
        - {below: [bpsh1, MAST-N], than: [bpsh1, MAST], metric: auc}
        - {below: [crware9, MAST-N], than: [crware9, MAST], metric: auc}
        - {below: [lbf, MAST-N], than: [lbf, MAST], metric: auc}
        - {below: [smax3m, MAST-N], than: [smax3m, MAST], metric: auc}
        - {below: [smax2s3z, MAST-N], than: [smax2s3z, MAST], metric: auc}
    - claim: "MAST-G improves on MAST-I: reaches at least its mean minus one std on every task (the paper: most scenarios)"
      checks:
        - {at_least: [bpsh1, MAST-G], than: [bpsh1, MAST-I], metric: final_return}
        - {at_least: [crware9, MAST-G], than: [crware9, MAST-I], metric: final_return}
        - {at_least: [lbf, MAST-G], than: [lbf, MAST-I], metric: final_return}
        - {at_least: [smax3m, MAST-G], than: [smax3m, MAST-I], metric: final_return}
        - {at_least: [smax2s3z, MAST-G], than: [smax2s3z, MAST-I], metric: final_return}
    - claim: "The PMA converges more reliably than the GCN: MAST at least MAST-G"
      checks:
        - {at_least: [bpsh1, MAST], than: [bpsh1, MAST-G], metric: final_return}
        - {at_least: [crware9, MAST], than: [crware9, MAST-G], metric: final_return}
        - {at_least: [lbf, MAST], than: [lbf, MAST-G], metric: final_return}
        - {at_least: [smax3m, MAST], than: [smax3m, MAST-G], metric: final_return}
        - {at_least: [smax2s3z, MAST], than: [smax2s3z, MAST-G], metric: final_return}
    - claim: "MAST outperforms MAPPO with MLPs (at least its mean minus one std on every task; Table 1)"
      checks:
        - {at_least: [bpsh1, MAST], than: [bpsh1, MAPPO (MLP)], metric: final_return}
        - {at_least: [crware9, MAST], than: [crware9, MAPPO (MLP)], metric: final_return}
        - {at_least: [lbf, MAST], than: [lbf, MAPPO (MLP)], metric: final_return}
        - {at_least: [smax3m, MAST], than: [smax3m, MAPPO (MLP)], metric: final_return}
        - {at_least: [smax2s3z, MAST], than: [smax2s3z, MAPPO (MLP)], metric: final_return}
# Measured with short runs of the quick budget's jobs (3 seeds; 10 updates of bpsh1-mast, lbf-mast and
# bpsh1-mappo-mlp, 5 of crware9-mast) on this project's 2-core Xeon with one XLA device while other jobs kept
# its load at 2-5: env steps per second of all seeds. These short runs are dominated by the final
# evaluation, so each rate is set between the start-to-end-less-compilation figure and the training-only
# one (bpsh1-mast 281 and 384, crware9-mast 341 and 672, lbf-mast 504 and 1,009, bpsh1-mappo-mlp 2,183 and
# 6,037). Compilation took 18-39 s. Not measured, taken from a like run: the ablations from their task's
# MAST (they cost 0.4-1 x MAST per agent-step in benchmarks/results/networks.json, so this errs long), the
# other MAPPO runs from bpsh1-mappo-mlp. Quick estimate from these: about 36 minutes.
reference:
  machine: a 2-core Intel Xeon under load 2-5 (one XLA device)
  compile_seconds: 35
  steps_per_second:
    bpsh1-mappo-mlp: 4000
    bpsh1-mast: 330
    bpsh1-mast-i: 330
    bpsh1-mast-e: 330
    bpsh1-mast-n: 330
    bpsh1-mast-g: 330
    crware9-mappo-mlp: 4000
    crware9-mast: 500
    crware9-mast-i: 500
    crware9-mast-e: 500
    crware9-mast-n: 500
    crware9-mast-g: 500
    lbf-mappo-mlp: 4000
    lbf-mast: 750
    lbf-mast-i: 750
    lbf-mast-e: 750
    lbf-mast-n: 750
    lbf-mast-g: 750
    # SMAX 3m, from 10-update runs of 3 seeds on a 2-core AMD EPYC at load 1-2 (training only,
    # compilation 34-36 s): MAPPO 26,717 and MAST 3,190 env steps/s; the ablations and 2s3z (10 units,
    # 3m's 6) not measured, set from 3m's MAST and half of it. The cpu budget then ran in 62 min.
    smax3m-mappo-mlp: 20000
    smax3m-mast: 3000
    smax3m-mast-i: 3000
    smax3m-mast-e: 3000
    smax3m-mast-n: 3000
    smax3m-mast-g: 3000
    smax2s3z-mappo-mlp: 12000
    smax2s3z-mast: 1500
    smax2s3z-mast-i: 1500
    smax2s3z-mast-e: 1500
    smax2s3z-mast-n: 1500
    smax2s3z-mast-g: 1500
