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


def mpe2_state(env: Any, dtype: Any = jnp.float32, version: int | None = None):
    """``(marlax_env, state)`` equivalent to a live mpe2 ``simple_spread`` or ``simple_tag``.

    Accepts the v3 scenarios (``simple_spread_v3``, ``simple_tag_v3``: mpe2
    1.0 and 1.1, without ``radius`` and ``knn_mode``) and the v4 ones
    (``simple_spread_v4``, ``simple_tag_v4``: mpe2 1.2). ``env`` may be the
    parallel or the AEC environment (wrapped or raw); it is unwrapped to the
    raw scenario and world. Positions, velocities and the step count are
    copied; options (agent counts, ``local_ratio``, ``max_cycles``,
    ``continuous_actions``, ``terminate_on_success``, ``num_agent_neighbors``,
    ``num_landmark_neighbors``, ``radius``, ``knn_mode``) are read from the
    environment. The marlax world follows the reference's version unless
    ``version`` (3 or 4) asks for the other episode-end rule. ``dtype`` is the
    float type of the state (float64 needs ``jax.enable_x64``). Curriculum is
    not modelled and raises.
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
    base, _, suffix = name.rpartition("_v")
    if base not in ("simple_spread", "simple_tag") or suffix not in ("3", "4"):
        raise MarlaxError(
            f"mpe2_state: unsupported mpe2 environment {name!r}; use simple_spread or simple_tag (v3 or v4)"
        )
    if getattr(scenario, "curriculum", False):
        raise MarlaxError("mpe2_state: curriculum=True is not supported; build the env without it")
    if version is None:
        version = int(suffix)
    if version not in (3, 4):
        raise MarlaxError(f"mpe2_state: version must be 3 or 4, got {version!r}")
    options = dict(
        max_cycles=int(raw.max_cycles),
        continuous_actions=bool(raw.continuous_actions),
        terminate_on_success=bool(getattr(scenario, "terminate_on_success", False)),
        num_agent_neighbors=getattr(scenario, "num_agent_neighbors", None),
        num_landmark_neighbors=getattr(scenario, "num_landmark_neighbors", None),
        radius=getattr(scenario, "radius", None),  # v3 scenarios have neither radius nor knn_mode
        knn_mode=getattr(scenario, "knn_mode", "compact"),
        version=version,
    )
    if base == "simple_spread":
        marlax_env = SimpleSpread(num_agents=len(world.agents), local_ratio=float(raw.local_ratio), **options)
    else:
        adversaries = [bool(a.adversary) for a in world.agents]
        num_adv = sum(adversaries)
        if adversaries != [True] * num_adv + [False] * (len(adversaries) - num_adv):
            raise MarlaxError("mpe2_state: simple_tag adversaries must come before good agents")
        marlax_env = SimpleTag(
            num_good=len(adversaries) - num_adv,
            num_adversaries=num_adv,
            num_obstacles=len(world.landmarks),
            **options,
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
