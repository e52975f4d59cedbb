"""The built-in environments, registered lazily as ``module:Class`` entries.

Importing this module imports no environment code; ``marlax.make`` imports a
world's module the first time it is built.
"""

from marlax.envs.core import register

register("simple_spread-v3", "marlax.envs.particle.simple_spread:SimpleSpread",
         "MPE cooperative navigation: N agents cover N landmarks (mpe2 simple_spread_v3)")
register("simple_tag-v3", "marlax.envs.particle.simple_tag:SimpleTag",
         "MPE predator-prey: adversaries chase good agents among obstacles (mpe2 simple_tag_v3)")
register("bps-v0", "marlax.envs.particle.blind_spread:BlindSpread",
         "SePS blind particle spread: colour groups each seek their own landmark, blind to colour")
register("bps_h-v0", "marlax.envs.particle.blind_spread:BlindSpread",
         "BPS-h: blind particle spread with a per-colour observation permutation", permute_obs=True)
