"""A scripted team for simple_spread: the script ``cover`` (:mod:`marlax.envs.scripted`).

Agents claim landmarks one after another in index order, each the nearest
landmark not claimed before it, and head for their own: the discrete move best
aligned with ``(landmark - position) - BRAKE * velocity`` (the braking term keeps
them from overshooting under the world's damping), no-op once within ``STOP``
of it. Continuous worlds push along the same vector.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from marlax.envs.core import Entities, MultiAgentEnv

BRAKE = 0.5
STOP = 0.05
# The particle worlds' discrete moves 1..4: left, right, down, up.
_MOVES = np.asarray([[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]], np.float32)


def cover_actions(env: MultiAgentEnv, entities: Entities) -> jax.Array:
    """Every agent's action (see the module docstring): ``[N]`` int32, or ``[N, 5]`` float32."""
    n = env.spec.num_agents
    pos, vel, marks = entities.pos[:n], entities.vel[:n], entities.pos[n : 2 * n]
    dist = jnp.linalg.norm(pos[:, None, :] - marks[None, :, :], axis=-1)  # [N, L]

    def claim(taken, row):
        pick = jnp.argmin(jnp.where(taken, jnp.inf, row))
        return taken.at[pick].set(True), pick

    _, target = jax.lax.scan(claim, jnp.zeros((n,), jnp.bool_), dist)  # [N]
    direction = marks[target] - pos - BRAKE * vel  # [N, 2]
    close = jnp.linalg.norm(marks[target] - pos, axis=-1) < STOP
    if env.spec.discrete:
        move = 1 + jnp.argmax(direction @ _MOVES.T, axis=-1)
        return jnp.where(close, 0, move).astype(jnp.int32)
    unit = direction / jnp.maximum(jnp.max(jnp.abs(direction), axis=-1, keepdims=True), 1e-6)
    unit = jnp.where(close[:, None], 0.0, unit)
    pos_part, neg_part = jnp.maximum(unit, 0.0), jnp.maximum(-unit, 0.0)
    zero = jnp.zeros_like(unit[:, :1])
    return jnp.concatenate([zero, neg_part[:, :1], pos_part[:, :1], neg_part[:, 1:], pos_part[:, 1:]], -1)
