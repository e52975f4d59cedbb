"""Wrappers that change an environment's episode bookkeeping or observations.

A wrapper that keeps state of its own wraps the inner state in a pytree with an
``inner`` field; :func:`base_state` follows ``inner`` down to the world's own
state (which always carries ``step``). All wrappers are pure and jittable.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Protocol

import jax
import jax.numpy as jnp
from flax import struct

from marlax.envs.core import EnvSpec, MultiAgentEnv
from marlax.errors import MarlaxError


def base_state(state: Any) -> Any:
    """The innermost environment state under any wrapper states."""
    while hasattr(state, "inner"):
        state = state.inner
    return state


def tree_select(pred: jax.Array, on_true: Any, on_false: Any) -> Any:
    """Leafwise ``where(pred, a, b)``; ``pred`` broadcasts over each leaf's leading axes."""

    def pick(a: jax.Array, b: jax.Array) -> jax.Array:
        p = jnp.reshape(pred, pred.shape + (1,) * (a.ndim - pred.ndim))
        return jnp.where(p, a, b)

    return jax.tree_util.tree_map(pick, on_true, on_false)


class Wrapper(MultiAgentEnv):
    """Delegates everything to ``env``; subclasses override what they change."""

    def __init__(self, env: MultiAgentEnv):
        self.env = env
        self.spec: EnvSpec = env.spec

    def _inner(self, state: Any) -> Any:
        return state

    def reset(self, key: jax.Array):
        return self.env.reset(key)

    def step(self, key: jax.Array, state: Any, actions: jax.Array):
        return self.env.step(key, state, actions)

    def action_mask(self, state: Any) -> jax.Array:
        return self.env.action_mask(self._inner(state))

    def global_state(self, state: Any) -> jax.Array:
        return self.env.global_state(self._inner(state))

    def observe(self, state: Any) -> jax.Array:
        return self.env.observe(self._inner(state))

    def entities(self, state: Any) -> Any:
        return self.env.entities(self._inner(state))

    def render(self, state: Any, ax: Any) -> None:
        self.env.render(self._inner(state), ax)

    @property
    def goal_tolerance(self) -> float:  # type: ignore[override]
        return self.env.goal_tolerance

    @property
    def demo_script(self) -> str:  # type: ignore[override]
        return self.env.demo_script

    def distance_to_goal(self, state: Any) -> jax.Array:
        return self.env.distance_to_goal(self._inner(state))

    def start_from(self, state: Any) -> tuple[jax.Array, Any]:
        """A wrapper passes a start state on only when it says how (its state or observation may
        differ from the world's); the others refuse in one line."""
        raise MarlaxError(
            f"{self.spec.name} wrapped by {type(self).__name__} cannot start an episode in a given state"
        )

    @property
    def unwrapped(self) -> MultiAgentEnv:
        return self.env.unwrapped


class TimeLimit(Wrapper):
    """Truncate (never terminate) once ``state.step >= max_steps``."""

    def __init__(self, env: MultiAgentEnv, max_steps: int):
        super().__init__(env)
        self.max_steps = int(max_steps)
        self.spec = dataclasses.replace(env.spec, episode_limit=self.max_steps)

    def step(self, key, state, actions):
        obs, state, reward, terminated, truncated, info = self.env.step(key, state, actions)
        truncated = jnp.logical_or(truncated, base_state(state).step >= self.max_steps)
        return obs, state, reward, terminated, jnp.logical_and(truncated, ~terminated), info

    def start_from(self, state):
        return self.env.start_from(state)


@struct.dataclass
class StatsState:
    """Episode statistics beside the inner state: running return ``[N]`` and length ``[]``."""

    inner: Any
    episode_return: jax.Array
    episode_length: jax.Array


class EpisodeStats(Wrapper):
    """Accumulate per-agent returns and lengths.

    ``info`` gains ``episode_return [N]`` and ``episode_length []`` (the running
    values including this step) and ``episode_end []`` (True on the step that
    ends an episode, when those values are the finished episode's).
    """

    def _inner(self, state):
        return state.inner

    def reset(self, key):
        obs, inner = self.env.reset(key)
        zero = jnp.zeros((self.spec.num_agents,), jnp.float32)
        return obs, StatsState(inner, zero, jnp.zeros((), jnp.int32))

    def step(self, key, state, actions):
        obs, inner, reward, terminated, truncated, info = self.env.step(key, state.inner, actions)
        done = jnp.logical_or(terminated, truncated)
        ret = state.episode_return + reward
        length = state.episode_length + 1
        info = {**info, "episode_return": ret, "episode_length": length, "episode_end": done}
        new = StatsState(inner, jnp.where(done, 0.0, ret), jnp.where(done, 0, length))
        return obs, new, reward, terminated, truncated, info

    def start_from(self, state):
        """An episode from the inner ``state`` (the inner env's own), with fresh statistics."""
        obs, inner = self.env.start_from(state)
        zero = jnp.zeros((self.spec.num_agents,), jnp.float32)
        return obs, StatsState(inner, zero, jnp.zeros((), jnp.int32))


class AutoReset(Wrapper):
    """Start a new episode when one ends; ``info["final_obs"]`` keeps the last observation.

    ``info["final_global_state"]`` is the last global state, so learners can
    bootstrap on truncation. For a single environment the reset runs under
    ``lax.cond`` (only when needed); for batches prefer :class:`VecEnv`, whose
    reset is decided once for the whole batch.
    """

    def step(self, key, state, actions):
        step_key, reset_key = jax.random.split(key)
        obs, state, reward, terminated, truncated, info = self.env.step(step_key, state, actions)
        done = jnp.logical_or(terminated, truncated)
        info = {**info, "final_obs": obs, "final_global_state": self.env.global_state(state)}
        obs, state = jax.lax.cond(done, lambda: self.env.reset(reset_key), lambda: (obs, state))
        return obs, state, reward, terminated, truncated, info


def append_agent_id(x: jax.Array) -> jax.Array:
    """``x [..., N, D]`` with agent ``i``'s one-hot id appended to its row: ``[..., N, D + N]``."""
    n = x.shape[-2]
    ids = jnp.broadcast_to(jnp.eye(n, dtype=x.dtype), (*x.shape[:-1], n))
    return jnp.concatenate([x, ids], axis=-1)


class AgentId(Wrapper):
    """Append a one-hot agent id to every observation: ``[N, D] -> [N, D + N]``."""

    def __init__(self, env: MultiAgentEnv):
        super().__init__(env)
        n, d = env.spec.num_agents, env.spec.obs_dim
        self.spec = dataclasses.replace(env.spec, obs_sizes=(d + n,) * n)

    def _with_id(self, obs: jax.Array) -> jax.Array:
        return append_agent_id(obs)

    def reset(self, key):
        obs, state = self.env.reset(key)
        return self._with_id(obs), state

    def step(self, key, state, actions):
        obs, state, reward, terminated, truncated, info = self.env.step(key, state, actions)
        return self._with_id(obs), state, reward, terminated, truncated, info

    def observe(self, state):
        return self._with_id(self.env.observe(state))

    def start_from(self, state):
        obs, state = self.env.start_from(state)
        return self._with_id(obs), state


class StartRule(Protocol):
    """Where a :class:`VecEnv`'s episodes start instead of its env's reset (a backward curriculum).

    A wrapper on the env chain (``.env`` links, from the VecEnv's env down) that has a
    ``start_rule`` attribute hands it to the VecEnv. The rule's state sits beside the copies in
    the VecEnv's state (:class:`StartsState`); its leaves either have the copies' leading ``[E]``
    axis or are shared by the batch.
    """

    def init(self, vec: VecEnv, key: jax.Array) -> tuple[jax.Array, Any, Any]:
        """The first episodes: ``(obs [E, N, D], copies [E, ...], rule state)``."""
        ...

    def restart(
        self, vec: VecEnv, key: jax.Array, obs: jax.Array, copies: Any, rule: Any, done: jax.Array
    ) -> tuple[jax.Array, Any, Any]:
        """New episodes for the copies where ``done [E]`` (called only at a step where one ended);
        ``vec.reset_finished`` resets them in passes with a reset of the rule's own."""
        ...


@struct.dataclass
class StartsState:
    """A :class:`VecEnv` state under a :class:`StartRule`: the copies ``[E, ...]`` and the rule's state."""

    inner: Any
    rule: Any


def start_rule(env: Any) -> StartRule | None:
    """The start rule a wrapper on ``env``'s chain carries (``start_rule``), or None."""
    while env is not None:
        rule = getattr(env, "start_rule", None)
        if rule is not None:
            return rule
        env = getattr(env, "env", None)
    return None


class VecEnv:
    """``num_envs`` copies of ``env`` stepped together, with batch-level auto-reset.

    Shapes gain a leading ``E`` axis: ``obs [E, N, D]``, ``reward [E, N]``,
    ``terminated/truncated [E]``. Copy ``e`` always restarts from the ``e``-th
    of ``E`` keys split from the step's reset key. A step where no copy finished
    resets nothing (a ``cond``); otherwise a ``while_loop`` resets the finished
    copies, ``reset_slots = k`` per pass: each pass gathers up to ``k`` of
    them, resets them and scatters them back, so worlds whose episodes end at
    scattered times (LBF, coverage) pay for a small reset, not a whole batch,
    at almost every step. With ``reset_slots = 0`` there is no loop: the whole
    batch is reset and kept where done, which suits worlds whose copies all
    end together. Either way the result is the same, and the program holds one copy
    of the reset (each copy is a few dozen kernels to compile). Default: ``0``
    for worlds that never end before their time limit (``spec.terminates``
    false: copies started together end together), else ``E / 16``.

    ``sync_axis`` names a ``vmap`` axis (the seeds) over which this batch is
    mapped. Under ``vmap`` a ``cond`` whose predicate differs between the mapped
    copies becomes a select that computes the reset at every step; with
    ``sync_axis`` the copies agree (``lax.pmax``: reset if any of them must),
    and the ``cond`` stays a real branch. The loop needs no such help: under
    ``vmap`` it runs as many passes as the copy that needs most, and copies with
    nothing left to reset keep their values.
    ``info["final_obs"] [E, N, D]`` and ``info["final_global_state"] [E, S]``
    hold the pre-reset values, and with ``final_entities`` so does
    ``info["final_entities"]`` (for networks that read the world's entities).

    When a wrapper on ``env``'s chain carries a :class:`StartRule` (``start_rule``), episodes
    start where the rule says instead of at ``env.reset``, and the state is a
    :class:`StartsState`; the other methods take either state alike.
    """

    def __init__(
        self,
        env: MultiAgentEnv,
        num_envs: int,
        reset_slots: int | None = None,
        sync_axis: str | None = None,
        final_entities: bool = False,
    ):
        self.env = env
        self.final_entities = final_entities
        self.num_envs = int(num_envs)
        self.spec = env.spec
        if reset_slots is None:
            reset_slots = max(1, self.num_envs // 16) if env.spec.terminates else 0
        self.reset_slots = int(reset_slots)
        self.sync_axis = sync_axis
        self.starts = start_rule(env)

    def _copies(self, state: Any) -> Any:
        """The copies' states ``[E, ...]`` (without a start rule's state)."""
        return state.inner if self.starts is not None else state

    def reset(self, key: jax.Array):
        if self.starts is not None:
            obs, copies, rule = self.starts.init(self, key)
            return obs, StartsState(copies, rule)
        return jax.vmap(self.env.reset)(jax.random.split(key, self.num_envs))

    def step(self, key: jax.Array, state: Any, actions: jax.Array):
        step_key, reset_key = jax.random.split(key)
        keys = jax.random.split(step_key, self.num_envs)
        rule = state.rule if self.starts is not None else None
        obs, state, reward, terminated, truncated, info = jax.vmap(self.env.step)(
            keys, self._copies(state), actions
        )
        done = jnp.logical_or(terminated, truncated)
        info = {**info, "final_obs": obs, "final_global_state": jax.vmap(self.env.global_state)(state)}
        if self.final_entities:
            info["final_entities"] = jax.vmap(self.env.entities)(state)
        any_done = jnp.any(done)
        if self.sync_axis is not None:
            any_done = jax.lax.pmax(any_done.astype(jnp.int32), self.sync_axis) > 0
        if self.starts is not None:
            obs, state, rule = jax.lax.cond(
                any_done,
                lambda: self.starts.restart(self, reset_key, obs, state, rule, done),
                lambda: (obs, state, rule),
            )
            return obs, StartsState(state, rule), reward, terminated, truncated, info
        obs, state = jax.lax.cond(
            any_done, lambda: self.reset_finished(reset_key, obs, state, done), lambda: (obs, state)
        )
        return obs, state, reward, terminated, truncated, info

    def reset_finished(
        self, key: jax.Array, obs: jax.Array, state: Any, done: jax.Array, reset: Any = None
    ) -> tuple[jax.Array, Any]:
        """``obs [E, N, D]`` and ``state`` with every copy where ``done [E]`` reset.

        ``reset(keys [k, 2]) -> (obs [k, ...], state [k, ...])`` resets ``k`` copies (default: the
        env's reset, vmapped); ``state`` may be any pytree with the copies' leading axis, so a
        start rule can scatter per-copy values of its own beside the copies' states.
        """
        e = self.num_envs
        # Split inside the branch, so that a step where nothing ends draws no reset keys.
        reset_keys = jax.random.split(key, e)
        reset = jax.vmap(self.env.reset) if reset is None else reset

        if self.reset_slots == 0:  # one whole-batch reset, kept where done
            new_obs, new_state = reset(reset_keys)
            return tree_select(done, new_obs, obs), tree_select(done, new_state, state)

        def reset_some(carry):
            obs, state, todo = carry
            # The next finished copies' indices, padded with E (out of range: gathers clamp, scatters drop).
            idx = jnp.nonzero(todo, size=self.reset_slots, fill_value=e)[0]
            new_obs, new_state = reset(reset_keys[jnp.minimum(idx, e - 1)])

            def put(old: jax.Array, new: Any) -> jax.Array:
                return old.at[idx].set(new, mode="drop")

            return put(obs, new_obs), jax.tree_util.tree_map(put, state, new_state), put(todo, False)

        obs, state, _ = jax.lax.while_loop(lambda carry: jnp.any(carry[2]), reset_some, (obs, state, done))
        return obs, state

    def action_mask(self, state: Any) -> jax.Array:
        return jax.vmap(self.env.action_mask)(self._copies(state))

    def global_state(self, state: Any) -> jax.Array:
        return jax.vmap(self.env.global_state)(self._copies(state))

    def entities(self, state: Any) -> Any:
        """The world's entities of every copy, batched ``[E, ...]``."""
        return jax.vmap(self.env.entities)(self._copies(state))
