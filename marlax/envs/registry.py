"""The built-in environments, registered lazily as ``module:Class`` entries.

Importing this module imports no environment code; ``marlax.make`` imports a
world's module the first time it is built.
"""

from marlax.envs.core import register, register_family, register_wrappers

# The two-robot worlds' info metrics, declared with their ids (envs.core.METRIC_KINDS): reaching both
# goals and colliding are events of an episode, reported as the fraction of episodes they happen in.
BASE_GOAL_METRICS = {"success": "rate", "collision": "rate", "agent_distance": "mean"}

register(
    "simple_spread-v3",
    "marlax.envs.particle.simple_spread:SimpleSpread",
    "MPE cooperative navigation: N agents cover N landmarks (mpe2 simple_spread_v3)",
)
register(
    "simple_tag-v3",
    "marlax.envs.particle.simple_tag:SimpleTag",
    "MPE predator-prey: adversaries chase good agents among obstacles (mpe2 simple_tag_v3)",
)
register(
    "simple_spread-v4",
    "marlax.envs.particle.simple_spread:SimpleSpread",
    "MPE cooperative navigation (mpe2 1.2.0 simple_spread_v4: success on the last cycle terminates)",
    version=4,
)
register(
    "simple_tag-v4",
    "marlax.envs.particle.simple_tag:SimpleTag",
    "MPE predator-prey (mpe2 1.2.0 simple_tag_v4: success on the last cycle terminates)",
    version=4,
)
register(
    "bps-v0",
    "marlax.envs.particle.blind_spread:BlindSpread",
    "SePS blind particle spread: colour groups each seek their own landmark, blind to colour",
)
register(
    "bps_h-v0",
    "marlax.envs.particle.blind_spread:BlindSpread",
    "BPS-h: blind particle spread with a per-colour observation permutation",
    permute_obs=True,
)
register(
    "coverage-v0",
    "marlax.envs.grid.coverage:AreaCoverage",
    "Area coverage / cooperative cleaning: robots with forward view cones cover every free tile",
)
register(
    "base_goal-v0",
    "marlax.envs.grid.base_goal:BaseGoal",
    "Two robots move from bases to goals on a 30x30 grid without colliding (MAAC robots paper)",
    metric_kinds=BASE_GOAL_METRICS,
)
register(
    "base_goal_continuous-v0",
    "marlax.envs.grid.base_goal:BaseGoalContinuous",
    "Two robots, bases and landmarks in a 400x400 px arena; outbound or return task (MAAC robots paper)",
    metric_kinds=BASE_GOAL_METRICS,
)
register(
    "rware-v0",
    "marlax.envs.grid.rware:Warehouse",
    "Robot warehouse: robots fetch requested shelves to the goals (rware 2.0.0 rules and observations)",
)
register(
    "crware-v0",
    "marlax.envs.grid.rware:Warehouse",
    "SePS coloured robot warehouse: colour groups with own shelves, observation and action spaces",
    num_colours=2,
)
register(
    "football-v0",
    "marlax.envs.football.env:Football",
    "GRF-like football: GRF's pitch, 19 actions, game modes, scenarios, built-in AI and simple115v2",
)
register(
    "lbf-v0",
    "marlax.envs.grid.lbf:LevelBasedForaging",
    "Level-based foraging: agents with levels load food together (lbforaging 2.0.0 rules)",
)

# Options every world accepts (`marlax.make(id, obs_frame=..., shaping=[...])`), applied as wrappers in
# this order: observations (frame, radius, control), reward shaping, then scripted agents, who act
# on the observations the others see (docs/observations.md).
register_wrappers("marlax.envs.observations")
register_wrappers("marlax.envs.shaping")
register_wrappers("marlax.envs.scripted")

# JaxMARL's worlds (SMAX maps, MPE): their ids are listed always (the adapter module, not JaxMARL, is
# imported when an id of the family is first looked up or all ids are listed); building one needs
# the `jaxmarl` extra. The adapter lives in `marlax.interop`, above `envs`, so it is named, not imported.
register_family("jaxmarl/", "marlax.interop.jaxmarl:register_worlds")
