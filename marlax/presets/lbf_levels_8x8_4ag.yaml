# SePS LBF: 8x8 grid, 4 agents of persistent levels 1, 1, 2, 2 (the agent types), 3 food of level 2
# Our copy of the paper has lost its grid, agent and food counts, so this is our choice, made so that levels
# decide who can load what: every item is of level 2, so a level-2 agent loads any food alone and a level-1
# agent never does (it needs a second loader: the other level-1 agent or a level-2 one, with whom it shares
# the reward in proportion to level). As in the paper, agents see positions and food levels within sight 2
# but no agent levels, so only their transitions and rewards tell the levels apart.
# Why level-2 food only: the encoder-decoder can tell agents apart only where the outcome of (observation,
# action) depends on the level, and in LBF that is a load that succeeds for one level and fails for the
# other. Food of level 1 is loaded by either level, with the same normalised reward when loaded alone, so
# with food of level 1 or 2 (lbforaging's draw) only half the items inform, and random play rarely loads:
# about 2% of the agents' steps are loads. SePS's clustering with random data (K chosen) recovered the
# levels for 1 of 5 seeds at 8,000 and 32,000 pre-training steps and 3 of 5 at 64,000 with food of level
# 1-2; with level-2 food for 1 of 5 at 8,000, 3 of 5 at 32,000 and 5 of 5 at 64,000 (docs/seps.md), hence
# seps.pretrain_steps.
base: a2c_seps
env:
  id: lbf-v0
  options:
    size: 8
    num_agents: 4
    num_food: 3
    sight: 2
    fixed_levels: [1, 1, 2, 2]
    min_food_level: 2
    max_food_level: 2
    observe_agent_levels: false
    max_steps: 50
seps:
  pretrain_steps: 64000
train:
  total_steps: null
  total_updates: 125000
