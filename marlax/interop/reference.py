"""Converters from live reference environments to equivalent marlax environments and states.

Each converter takes a reset (or stepped) reference environment and returns
``(marlax_env, marlax_state)`` such that stepping both with the same actions
gives the same observations and rewards. Reference packages are imported
lazily, inside the converters.
"""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp
import numpy as np

from marlax.errors import MarlaxError


def mpe2_state(env: Any, dtype: Any = jnp.float32):
    """``(marlax_env, state)`` equivalent to a live mpe2 ``simple_spread_v3`` or ``simple_tag_v3``.

    ``env`` may be the parallel or the AEC environment (wrapped or raw); it is
    unwrapped to the raw scenario and world. Positions, velocities and the step
    count are copied; options (agent counts, ``local_ratio``, ``max_cycles``,
    ``continuous_actions``) are read from the environment. ``dtype`` is the
    float type of the state (float64 needs ``jax.enable_x64``). Curriculum,
    early termination and partial observability are not modelled and raise.
    """
    import mpe2  # noqa: F401  (fails early with a clear ImportError when mpe2 is absent)

    from marlax.envs.particle.physics import ParticleState
    from marlax.envs.particle.simple_spread import SimpleSpread
    from marlax.envs.particle.simple_tag import SimpleTag

    raw = getattr(env, "unwrapped", env)
    scenario, world = getattr(raw, "scenario", None), getattr(raw, "world", None)
    if scenario is None or world is None:
        raise MarlaxError(f"mpe2_state: {type(env).__name__} is not an mpe2 environment")
    name = raw.metadata.get("name", "")
    for option in ("curriculum", "terminate_on_success"):
        if getattr(scenario, option, False):
            raise MarlaxError(f"mpe2_state: {option}=True is not supported; build the env without it")
    for option in ("num_agent_neighbors", "num_landmark_neighbors"):
        if getattr(scenario, option, None) is not None:
            raise MarlaxError(f"mpe2_state: {option} (partial observability) is not supported")

    continuous = bool(raw.continuous_actions)
    if name == "simple_spread_v3":
        marlax_env = SimpleSpread(
            num_agents=len(world.agents),
            local_ratio=float(raw.local_ratio),
            max_cycles=int(raw.max_cycles),
            continuous_actions=continuous,
        )
    elif name == "simple_tag_v3":
        adversaries = [bool(a.adversary) for a in world.agents]
        num_adv = sum(adversaries)
        if adversaries != [True] * num_adv + [False] * (len(adversaries) - num_adv):
            raise MarlaxError("mpe2_state: simple_tag adversaries must come before good agents")
        marlax_env = SimpleTag(
            num_good=len(adversaries) - num_adv,
            num_adversaries=num_adv,
            num_obstacles=len(world.landmarks),
            max_cycles=int(raw.max_cycles),
            continuous_actions=continuous,
        )
    else:
        raise MarlaxError(
            f"mpe2_state: unsupported mpe2 environment {name!r}; use simple_spread_v3 or simple_tag_v3"
        )

    entities = list(world.agents) + list(world.landmarks)
    pos = np.stack([np.asarray(e.state.p_pos, np.float64) for e in entities])
    vel = np.stack([np.asarray(e.state.p_vel, np.float64) for e in entities])
    sizes = np.asarray([e.size for e in entities])
    if not np.allclose(sizes, marlax_env.bodies.size):
        raise MarlaxError("mpe2_state: entity sizes differ from the scenario's defaults")
    state = ParticleState(
        step=jnp.asarray(int(raw.steps), jnp.int32),
        pos=jnp.asarray(pos, dtype),
        vel=jnp.asarray(vel, dtype),
    )
    return marlax_env, state


def lbforaging_state(env: Any, **options: Any):
    """``(marlax_env, state)`` equivalent to a live ``lbforaging`` environment (see ``lbf_reference``)."""
    from marlax.interop.lbf_reference import lbforaging_state as convert

    return convert(env, **options)


def rware_state(env: Any):
    """``(marlax_env, state)`` equivalent to a live ``rware`` warehouse (see ``rware_reference``)."""
    from marlax.interop.rware_reference import rware_state as convert

    return convert(env)
