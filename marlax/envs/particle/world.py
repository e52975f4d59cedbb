"""The reset and step every particle world shares; worlds add bodies, observations and rewards."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from marlax.envs.core import MultiAgentEnv
from marlax.envs.particle import physics
from marlax.envs.particle.physics import ParticleState


class ParticleWorld(MultiAgentEnv):
    """Entities spawn uniformly, move by the shared physics, and are truncated at ``max_cycles``.

    Subclasses set ``bodies`` (:class:`~marlax.envs.particle.physics.Bodies`),
    ``spawn`` (``[E]`` half-widths of each entity's uniform spawn box),
    ``max_cycles`` and ``continuous``, and define ``observe(state) -> [N, D]``
    and ``_reward(state) -> (reward [N], info)``.

    A world with ``terminate_on_success`` also defines ``_success(state) -> []``
    bool (from the state after the move) and terminates the episode when it
    holds. A step that succeeds at ``max_cycles`` ends once, with one flag:
    truncated when ``success_over_limit`` is false (mpe2's v3 scenarios, where
    the time limit came first) and terminated when it is true (mpe2's v4
    scenarios, which test success first). Without ``terminate_on_success`` no
    particle world terminates. ``velocity_first`` selects the original MPE's
    integration order (see :mod:`~marlax.envs.particle.physics`).
    """

    bodies: physics.Bodies
    spawn: np.ndarray
    max_cycles: int
    continuous: bool = False
    terminate_on_success: bool = False
    success_over_limit: bool = False
    velocity_first: bool = False

    def _reward(self, state: ParticleState) -> tuple[jax.Array, dict[str, Any]]:
        raise TypeError(f"{type(self).__name__} must define _reward")

    def _success(self, state: ParticleState) -> jax.Array:
        raise TypeError(f"{type(self).__name__} must define _success to terminate on success")

    def episode_end(self, state: ParticleState) -> tuple[jax.Array, jax.Array]:
        """``(terminated, truncated)`` after a step that produced ``state``; never both true."""
        limit = state.step >= self.max_cycles
        if not self.terminate_on_success:
            return jnp.zeros((), jnp.bool_), limit
        success = self._success(state)
        if self.success_over_limit:
            return success, limit & ~success
        return success & ~limit, limit

    def reset(self, key: jax.Array) -> tuple[jax.Array, ParticleState]:
        pos = physics.uniform_positions(key, self.spawn)
        vel = jnp.zeros((len(self.spawn), 2), jnp.float32)
        state = ParticleState(step=jnp.zeros((), jnp.int32), pos=pos, vel=vel)
        return self.observe(state), state

    def start_from(self, state: ParticleState) -> tuple[jax.Array, ParticleState]:
        """An episode from ``state`` (positions and velocities as given), its step count at 0."""
        state = state.replace(step=jnp.zeros((), jnp.int32))
        return self.observe(state), state

    def step(self, key: jax.Array, state: ParticleState, actions: jax.Array):
        pos, vel = physics.physics_step(
            self.bodies, state.pos, state.vel, actions, self.continuous, self.velocity_first
        )
        state = ParticleState(step=state.step + 1, pos=pos, vel=vel)
        # observe and _reward share their relative positions once compiled (XLA merges them).
        obs = self.observe(state)
        reward, info = self._reward(state)
        terminated, truncated = self.episode_end(state)
        return obs, state, reward, terminated, truncated, info
