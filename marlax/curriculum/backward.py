"""The backward curriculum's draws and the start rule that puts them in a VecEnv's auto-reset.

BMRL (section 4.2): an episode starts at a demonstration state near the goal,
and the curriculum level ``t_i`` moves the starts back along the trajectories:

* trajectory ``l`` with probability ``softmax(-d)_l``, ``d_l`` the distance to
  the goal of trajectory ``l``'s final state (:func:`trajectory_probabilities`);
* an offset ``k`` from the truncated geometric ``p(k) = q (1 - q)^k`` for
  ``k < t_i`` and the remaining mass ``(1 - q)^{t_i}`` at ``k = t_i``
  (:func:`offset_probabilities`, :func:`draw_offset`);
* the start state ``tau_{l, T_l - 1 - k}``, counted back from the trajectory's
  last stored state (the one before its last action), clamped at its first.

A start farther from the goal than the world's own initial states (the distance
of a reset drawn with it, or of the trajectory's first state:
``forward_reference``) is replaced by that normal reset: forward learning,
whose share grows as the level does.

The level rule (the paper gives none): episodes that started from a
demonstration at the current level are counted per seed; once ``min_episodes``
of them ended and their success rate (ended at most ``success_distance`` from the
goal) is at least ``threshold``, the level grows by ``level_step`` (up to
``max_level``) and the count starts again. The learner wrapper
(:mod:`marlax.curriculum.learner`) applies it after every update.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from marlax.curriculum.config import CurriculumConfig
from marlax.curriculum.demos import Demos
from marlax.envs.core import MultiAgentEnv
from marlax.envs.wrappers import VecEnv, Wrapper, tree_select


def trajectory_probabilities(final_distance: np.ndarray) -> np.ndarray:
    """``softmax(-d)`` ``[L]``: how often each trajectory is drawn."""
    logits = -np.asarray(final_distance, np.float64)
    weights = np.exp(logits - logits.max())
    return weights / weights.sum()


def offset_probabilities(q: float, level: int) -> np.ndarray:
    """``p(k)`` for ``k = 0..level`` ``[level + 1]``: the truncated geometric of the module docstring."""
    k = np.arange(level + 1)
    p = q * (1.0 - q) ** k
    p[level] = (1.0 - q) ** level
    return p


def draw_offset(key: jax.Array, q: float, level: jax.Array) -> jax.Array:
    """One ``k`` ``[]`` int32 from :func:`offset_probabilities` (inverse CDF of the geometric,
    ``floor(log u / log(1 - q))``, truncated at ``level``)."""
    u = jax.random.uniform(key, (), minval=jnp.finfo(jnp.float32).tiny, maxval=1.0)
    k = jnp.floor(jnp.log(u) / jnp.log1p(-q)) if q < 1.0 else jnp.zeros(())
    return jnp.minimum(k, level.astype(jnp.float32)).astype(jnp.int32)


@struct.dataclass
class Start:
    """The episode each copy is in: from a demonstration (``backward``) or a normal reset, the
    level it was drawn at and its start state's distance to the goal (each ``[E]``)."""

    backward: jax.Array
    level: jax.Array
    distance: jax.Array


@struct.dataclass
class CurriculumState:
    """The curriculum's part of a VecEnv state (:class:`~marlax.envs.wrappers.StartsState`).

    Attributes:
        level: ``[]`` int32, ``t_i``.
        starts: :class:`Start` of the copies' current episodes ``[E]``.
        level_episodes: ``[E]`` int32, episodes from demonstrations at this level that ended.
        level_successes: ``[E]`` int32, those of them that reached the goal.
        window: ``[5, E]`` float32 counts since the learner last read them: starts, forward
            starts, summed start distance, ended backward episodes, their successes.
    """

    level: jax.Array
    starts: Start
    level_episodes: jax.Array
    level_successes: jax.Array
    window: jax.Array


class BackwardCurriculum:
    """The :class:`~marlax.envs.wrappers.StartRule` of a backward curriculum over ``demos`` of world
    ``env`` (see the module docstring)."""

    def __init__(self, env: MultiAgentEnv, demos: Demos, options: CurriculumConfig):
        self.options = options
        self.q = float(options.q)
        self.demos = demos
        self.states = jax.tree_util.tree_map(np.asarray, demos.states)  # [L, T, ...]
        self.length = np.asarray(demos.length, np.int32)
        self.distance = np.asarray(demos.distance, np.float32)  # [L, T]
        self.logits = -np.asarray(demos.final_distance, np.float32)
        longest = int(self.length.max()) - 1
        self.max_level = int(options.max_level) if options.max_level else max(longest, 0)
        self.start_level = min(int(options.start_level), self.max_level)
        tolerance = env.goal_tolerance if options.success_distance is None else options.success_distance
        self.success_distance = float(tolerance)

    def draw(self, key: jax.Array, level: jax.Array) -> tuple[jax.Array, jax.Array]:
        """``(l, t)`` ``[]`` int32: a trajectory and the index of its start state."""
        traj_key, offset_key = jax.random.split(key)
        traj = jax.random.categorical(traj_key, jnp.asarray(self.logits)).astype(jnp.int32)
        k = draw_offset(offset_key, self.q, level)
        t = jnp.clip(jnp.asarray(self.length)[traj] - 1 - k, 0, self.distance.shape[1] - 1)
        return traj, t

    def start(self, env: MultiAgentEnv, key: jax.Array, level: jax.Array) -> tuple[jax.Array, Any]:
        """One copy's new episode in ``env`` (the VecEnv's): ``(obs, (state, Start))``."""
        draw_key, reset_key = jax.random.split(key)
        traj, t = self.draw(draw_key, level)
        demo = jax.tree_util.tree_map(lambda x: jnp.asarray(x)[traj, t], self.states)
        distance = jnp.asarray(self.distance)
        d_start = distance[traj, t]
        reset_obs, reset_state = env.reset(reset_key)
        d_reset = env.distance_to_goal(reset_state)
        reference = d_reset if self.options.forward_reference == "reset" else distance[traj, 0]
        forward = d_start > reference
        start_obs, start_state = env.start_from(demo)
        obs, state = tree_select(forward, (reset_obs, reset_state), (start_obs, start_state))
        return obs, (state, Start(~forward, level, jnp.where(forward, d_reset, d_start)))

    def init(self, vec: VecEnv, key: jax.Array) -> tuple[jax.Array, Any, CurriculumState]:
        e = vec.num_envs
        level = jnp.asarray(self.start_level, jnp.int32)
        obs, (copies, starts) = jax.vmap(lambda k: self.start(vec.env, k, level))(jax.random.split(key, e))
        zeros = jnp.zeros((e,), jnp.int32)
        rule = CurriculumState(level, starts, zeros, zeros, jnp.zeros((5, e), jnp.float32))
        return obs, copies, self._count_starts(rule, jnp.ones((e,), jnp.bool_))

    def restart(
        self, vec: VecEnv, key: jax.Array, obs: jax.Array, copies: Any, rule: CurriculumState, done: jax.Array
    ) -> tuple[jax.Array, Any, CurriculumState]:
        success = jax.vmap(vec.env.distance_to_goal)(copies) <= self.success_distance  # [E]
        ended = done & rule.starts.backward
        at_level = ended & (rule.starts.level == rule.level)
        window = (
            rule.window.at[3].add(ended.astype(jnp.float32)).at[4].add((ended & success).astype(jnp.float32))
        )
        rule = rule.replace(
            level_episodes=rule.level_episodes + at_level,
            level_successes=rule.level_successes + (at_level & success),
            window=window,
        )

        def reset(keys: jax.Array) -> tuple[jax.Array, Any]:
            return jax.vmap(lambda k: self.start(vec.env, k, rule.level))(keys)

        obs, (copies, starts) = vec.reset_finished(key, obs, (copies, rule.starts), done, reset)
        return obs, copies, self._count_starts(rule.replace(starts=starts), done)

    @staticmethod
    def _count_starts(rule: CurriculumState, new: jax.Array) -> CurriculumState:
        starts = rule.starts
        window = (
            rule.window.at[0]
            .add(new.astype(jnp.float32))
            .at[1]
            .add((new & ~starts.backward).astype(jnp.float32))
            .at[2]
            .add(jnp.where(new, starts.distance, 0.0))
        )
        return rule.replace(window=window)

    def advance(self, rule: CurriculumState, axis: str | None = None) -> CurriculumState:
        """The level rule (module docstring); ``axis``: sum the counts over data-parallel shards."""
        counts = jnp.stack([rule.level_episodes.sum(), rule.level_successes.sum()])
        if axis is not None:
            counts = jax.lax.psum(counts, axis)
        episodes, successes = counts[0], counts[1]
        up = (
            (episodes >= self.options.min_episodes)
            & (successes >= self.options.threshold * episodes)
            & (rule.level < self.max_level)
        )
        level = jnp.where(up, jnp.minimum(rule.level + self.options.level_step, self.max_level), rule.level)
        keep = lambda x: jnp.where(up, jnp.zeros_like(x), x)  # noqa: E731
        return rule.replace(
            level=level.astype(jnp.int32),
            level_episodes=keep(rule.level_episodes),
            level_successes=keep(rule.level_successes),
        )


class CurriculumEnv(Wrapper):
    """World ``env`` carrying a start rule for the VecEnv a learner builds on it; one copy of it
    resets, steps and observes exactly as ``env`` (evaluation plays the world itself)."""

    def __init__(self, env: MultiAgentEnv, rule: BackwardCurriculum):
        super().__init__(env)
        self.start_rule = rule

    def start_from(self, state: Any) -> tuple[jax.Array, Any]:
        return self.env.start_from(state)
