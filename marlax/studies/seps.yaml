# NoPS, FuPS, FuPS+id and SePS with A2C on BPS, BPS-h, C-RWARE and LBF (SePS paper, Table 2 and Figures 4-8)
description: >-
  Selective parameter sharing (Christianos et al., 2021) against no sharing (NoPS), full sharing
  (FuPS) and full sharing with one-hot agent ids (FuPS+id), all with the A2C of the authors' code:
  blind particle spread BPS (1)-(4) and BPS-h (1)-(3) with 15-30 agents, BPS-h with 100 and 200
  agents, coloured warehouses C-RWARE with 4, 8 and 16 agents in 2 colours and 9 agents in 3, and
  level-based foraging with persistent levels (Table 2, Figure 5); BPS-h with 10 agents in 1-5
  colours (Figure 4); SePS forced to K = 1..5 on C-RWARE with 9 agents (Figure 7); SePS's encoder
  means (Figure 6, on these worlds rather than SMAC); wall time per step (Figure 8); and the paper's
  qualitative claims checked against the runs. The quick budget trains BPS (1), BPS-h (1), C-RWARE
  9 agents 3 colours and LBF with all four methods, BPS-h 200 agents with FuPS and SePS only,
  Figure 4 at 1, 3 and 5 colours for NoPS and FuPS+id and Figure 7 at K = 1, 3, 5, with 3 seeds and
  far fewer updates (see budgets).
# Our copy of the paper has lost the number of seeds; 5 seeds is the count the study's clustering check
# (ground truth recovered for at least 4 of 5 seeds) is stated for.
seeds: 5
quick_minutes: 45
tasks:
  bps1: {title: "BPS (1): 15 agents, 3 colours"}
  bps2: {title: "BPS (2): 30 agents, 3 colours"}
  bps3: {title: "BPS (3): 30 agents, 5 colours"}
  bps4: {title: "BPS (4): 30 agents, 5 unequal colours"}
  bpsh1: {title: "BPS-h (1): 15 agents, 3 colours"}
  bpsh2: {title: "BPS-h (2): 30 agents, 3 colours"}
  bpsh3: {title: "BPS-h (3): 30 agents, 5 colours"}
  bpsh100: {title: "BPS-h: 100 agents, 4 colours of 25"}
  bpsh200: {title: "BPS-h: 200 agents, 4 colours of 50"}
  crware4: {title: "C-RWARE (1): tiny, 4 agents, 2 colours"}
  crware8: {title: "C-RWARE (2): small, 8 agents, 2 colours"}
  crware16: {title: "C-RWARE (3): medium, 16 agents, 2 colours"}
  crware9: {title: "C-RWARE: small, 9 agents, 3 colours"}
  lbf: {title: "LBF 8x8, 4 agents of levels 1, 1, 2, 2, 3 food"}
  bpsh10-1col: {title: "BPS-h, 10 agents, 1 colour"}
  bpsh10-2col: {title: "BPS-h, 10 agents, 2 colours"}
  bpsh10-3col: {title: "BPS-h, 10 agents, 3 colours"}
  bpsh10-4col: {title: "BPS-h, 10 agents, 4 colours"}
  bpsh10-5col: {title: "BPS-h, 10 agents, 5 colours"}
# C-RWARE (1)-(3) are taken to be the tiny, small and medium warehouses with 2 colours in that order (our
# copy has lost Table 1's rows). The 100-agent BPS-h (not in the paper's tables) is the 200-agent preset
# with 4 colours of 25, for Figure 8's time per step against 10, 30, 100 and 200 agents.
runs:
  - {task: bps1, preset: ia2c_bps1, grid: &methods {sharing.scheme: [none, full, full+id, seps]},
     names: &names {sharing.scheme: {none: NoPS, full: FuPS, full+id: FuPS+id, seps: SePS}}}
  - {task: bps2, preset: ia2c_bps2, grid: *methods, names: *names}
  - {task: bps3, preset: ia2c_bps3, grid: *methods, names: *names}
  - {task: bps4, preset: ia2c_bps4, grid: *methods, names: *names}
  - {task: bpsh1, preset: ia2c_bpsh1, grid: *methods, names: *names}
  - {task: bpsh2, preset: ia2c_bpsh2, grid: *methods, names: *names}
  - {task: bpsh3, preset: ia2c_bpsh3, grid: *methods, names: *names}
  - {task: bpsh100, preset: ia2c_bpsh_200ag, overrides: ["env.options.groups=[25,25,25,25]"],
     grid: *methods, names: *names}
  - {task: bpsh200, preset: ia2c_bpsh_200ag, grid: *methods, names: *names}
  # C-RWARE's SePS pre-trains on 32,000 random steps (ignored by the other schemes): at the default 8,000
  # the 9-agent world's clusters missed the colours (adjusted Rand index -0.05, 0.31 and 0.75 on 3 seeds),
  # at 32,000 they matched them on all 3 (37 s for 3 seeds); the other warehouses are not measured.
  - {task: crware4, preset: crware_tiny_4ag, overrides: &crware [seps.pretrain_steps=32000], grid: *methods,
     names: *names}
  - {task: crware8, preset: crware_small_8ag, overrides: *crware, grid: *methods, names: *names}
  - {task: crware16, preset: crware_medium_16ag, overrides: *crware, grid: *methods, names: *names}
  - {task: crware9, preset: crware_small_9ag_3col, overrides: *crware, grid: *methods, names: *names}
  - {task: lbf, preset: lbf_levels_8x8_4ag, grid: *methods, names: *names}
  # Figure 4: NoPS, FuPS and FuPS+id (the paper's three) as the colours go from 1 to 5.
  - {task: bpsh10-1col, preset: ia2c_bpsh_10ag_1col, grid: &three {sharing.scheme: [none, full, full+id]},
     names: *names}
  - {task: bpsh10-2col, preset: ia2c_bpsh_10ag_2col, grid: *three, names: *names}
  - {task: bpsh10-3col, preset: ia2c_bpsh_10ag_3col, grid: *three, names: *names}
  - {task: bpsh10-4col, preset: ia2c_bpsh_10ag_4col, grid: *three, names: *names}
  - {task: bpsh10-5col, preset: ia2c_bpsh_10ag_5col, grid: *three, names: *names}
  # SePS on 10 agents too, for Figure 8's time per step at 10 agents (not part of Figure 4).
  - {task: bpsh10-3col, method: SePS, preset: ia2c_bpsh_10ag_3col, overrides: [sharing.scheme=seps]}
  # Figure 7: SePS forced to K = 1..5 parameter sets on C-RWARE with 9 agents in 3 colours.
  - {task: crware9, method: SePS, preset: crware_small_9ag_3col,
     overrides: [sharing.scheme=seps, seps.pretrain_steps=32000],
     grid: {seps.k: [1, 2, 3, 4, 5]}, names: {seps.k: {1: K=1, 2: K=2, 3: K=3, 4: K=4, 5: K=5}}}
# The presets evaluate every 2,500 of their 125,000 updates (50 periodic evaluations) with sampled
# actions, as the maximum evaluation return is read from; 20 episodes per evaluation and seed (the paper
# does not say how many).
evaluation: {episodes: 20, greedy: false, periodic: 50}
budgets:
  # The paper's length: the presets' 125,000 A2C updates (8 environments x 5 steps: 5M environment steps
  # per seed), 5 seeds, every run.
  full:
    seeds: 5
  # Fits a 2-core CPU in 45 minutes: 3 seeds; only BPS (1), BPS-h (1), C-RWARE 9 agents 3 colours and LBF
  # with all four methods, BPS-h 200 agents with FuPS and SePS (100 updates: its time per step and SePS's
  # clustering, not learning), Figure 4 at 1, 3 and 5 colours for NoPS and FuPS+id, Figure 7 at K = 1, 3
  # and 5; 2,000-3,000 updates instead of 125,000 (see tasks); 10 periodic evaluations of 10 episodes.
  quick:
    seeds: 3
    only: [bps1, bpsh1, crware9-nops, crware9-fups, crware9-fupsplusid, crware9-seps, crware9-seps-k-1,
           crware9-seps-k-3, crware9-seps-k-5, lbf, bpsh200-fups, bpsh200-seps, bpsh10-1col-nops,
           bpsh10-1col-fupsplusid, bpsh10-3col-nops, bpsh10-3col-fupsplusid, bpsh10-5col-nops,
           bpsh10-5col-fupsplusid]
    tasks:
      bps1: [train.total_updates=3000]
      bpsh1: [train.total_updates=2000]
      crware9: [train.total_updates=3000]
      lbf: [train.total_updates=3000]
      # 2,000 pre-training steps instead of 8,000: 71 s instead of 412 s for 3 seeds of 200 agents, and
      # still K = 4 with adjusted Rand index 1 on every seed (measured); FuPS ignores it.
      bpsh200: [train.total_updates=100, seps.pretrain_steps=2000]
      bpsh10-1col: [train.total_updates=2000]
      bpsh10-3col: [train.total_updates=2000]
      bpsh10-5col: [train.total_updates=2000]
    evaluation: {episodes: 10, periodic: 10}
  # What a 2-core CPU trains in about two hours: Table 2's BPS (1), BPS-h (1) and C-RWARE 9 agents in 3
  # colours with all four methods at 1M environment steps per seed (25,000 updates, a fifth of the
  # paper's), and LBF at 500k, 3 seeds; the quick budget left C-RWARE at 0.10-0.15 for every method
  # and LBF at 1.0 for all, so these rows decide nothing there. 10 periodic evaluations of 10 episodes.
  cpu:
    description: >-
      BPS (1), BPS-h (1) and C-RWARE 9 agents 3 colours, all four methods, 1M environment steps per
      seed, and LBF at 500k, 3 seeds; about two hours on a 2-core CPU
    seeds: 3
    # One metrics row per 10 updates: 25,000 rows per seed would make the committed report's
    # metrics about 30 MB.
    overrides: [train.log_every=10]
    only: [bps1, bpsh1, crware9-nops, crware9-fups, crware9-fupsplusid, crware9-seps, lbf]
    tasks:
      bps1: [train.total_updates=25000]
      bpsh1: [train.total_updates=25000]
      crware9: [train.total_updates=25000]
      lbf: [train.total_updates=12500]
    evaluation: {episodes: 10, periodic: 10}
report:
  tables:
    - title: "Maximum evaluation return (Table 2; sampled actions, sum over agents)"
      metrics: [max_return]
    - title: Evaluation return at the end and over training
      metrics: [final_return, auc]
    - title: World metrics (final evaluation)
      metrics: [world]
  curves: eval
  sweeps:
    - title: "Figure 4: BPS-h, 10 agents, maximum evaluation return against colours"
      metric: max_return
      xlabel: number of colours
      tasks: {bpsh10-1col: 1, bpsh10-2col: 2, bpsh10-3col: 3, bpsh10-4col: 4, bpsh10-5col: 5}
      lines: [NoPS, FuPS, FuPS+id]
    - title: "Figure 7: C-RWARE, 9 agents in 3 colours, SePS forced to K parameter sets"
      metric: max_return
      xlabel: K (parameter sets)
      methods: {SePS K=1: 1, SePS K=2: 2, SePS K=3: 3, SePS K=4: 4, SePS K=5: 5}
      lines: [crware9]
    - title: "Figure 8 (b): BPS-h, wall time per environment step against agents"
      metric: step_time
      xlabel: agents
      tasks: {bpsh10-3col: 10, bpsh2: 30, bpsh100: 100, bpsh200: 200}
  step_times:
    title: "Figure 8: wall time per environment step"
    tasks: [bps1, bps2, bps3, bps4, bpsh1, bpsh2, bpsh3, bpsh200, lbf, crware4, crware8, crware16, crware9]
  embeddings: {title: "Figure 6: SePS encoder means", methods: [SePS]}
  claims:
    - claim: "FuPS+id deteriorates sharply, even with only three colours (Figure 4)"
      checks:
        - {below: [bpsh10-3col, FuPS+id], than: [bpsh10-3col, NoPS]}
        - {below: [bpsh10-3col, FuPS+id], than: [bpsh10-1col, FuPS+id]}
    - claim: "NoPS fails on C-RWARE (2) and (3) (below SePS by more than the spread of either)"
      checks:
        - {below: [crware8, NoPS], than: [crware8, SePS]}
        - {below: [crware16, NoPS], than: [crware16, SePS]}
    - claim: "SePS achieves the highest returns (best or within one std of the best, Table 2)"
      checks:
        - best: SePS
          among: [NoPS, FuPS, FuPS+id, SePS]
          tasks: [bps1, bps2, bps3, bps4, bpsh1, bpsh2, bpsh3, bpsh200, crware4, crware8, crware16, crware9,
                  lbf]
    - claim: "With 30 agents SePS needs about half of NoPS's training time (Figure 8; ratio 0.35-0.65)"
      checks:
        - {ratio: [bps2, SePS], to: [bps2, NoPS], metric: step_time, between: [0.35, 0.65]}
        - {ratio: [bps3, SePS], to: [bps3, NoPS], metric: step_time, between: [0.35, 0.65]}
        - {ratio: [bps4, SePS], to: [bps4, NoPS], metric: step_time, between: [0.35, 0.65]}
    - claim: "SePS reaches at least FuPS+id's maximum return minus one std on BPS (1) and C-RWARE 9 agents"
      checks:
        - {at_least: [bps1, SePS], than: [bps1, FuPS+id]}
        - {at_least: [crware9, SePS], than: [crware9, FuPS+id]}
    - claim: "At 200 agents SePS costs at most 1.5 x FuPS per environment step"
      checks:
        - {ratio: [bpsh200, SePS], to: [bpsh200, FuPS], metric: step_time, between: [0, 1.5]}
# Measured with short runs of the quick budget's settings (3 seeds, 2,000 updates with 10 periodic
# evaluations of 10 episodes; the 200-agent runs 100 updates) on this project's 2-core Xeon with one XLA
# device while other jobs kept its load at 3-8 (so the rates vary by 2x between runs): env steps per second
# of all seeds, from the start of the run to its end less compilation, so SePS's pre-training and the
# evaluations are included. Not measured, taken from a like run: bpsh1-* from bps1-*, crware9-seps-k-*
# from crware9-seps, bpsh10-*-fupsplusid from bpsh10-3col; the others take their task's mean. Quick
# estimate from these: about 38 minutes (the test checks it stays within 45). The whole quick budget then
# ran in 29 min 51 s on the same machine, LBF's SePS run with its 64,000 pre-training steps (two other
# studies and a benchmark beside it most of the time).
reference:
  machine: a 2-core Intel Xeon under load 3-8 (one XLA device)
  compile_seconds: 25
  steps_per_second:
    bps1-nops: 11300
    bps1-seps: 2520
    bpsh1-nops: 11300
    bpsh1-seps: 2520
    crware9-fupsplusid: 7550
    crware9-seps: 3690
    crware9-seps-k-1: 3690
    crware9-seps-k-3: 3690
    crware9-seps-k-5: 3690
    lbf-seps: 6960
    bpsh200-fups: 857
    bpsh200-seps: 53
    bpsh10-1col-fupsplusid: 19200
    bpsh10-3col-fupsplusid: 19200
    bpsh10-5col-fupsplusid: 19200
