"""Demonstrations: recorded state trajectories of a world, in one file with the world they came from.

A file (``.npz``, written atomically) holds ``L`` episodes padded to the
world's episode limit ``T``:

* ``state/<path>`` ``[L, T, ...]``: the world's state pytree before each step's
  action (``<path>`` is the leaf's ``jax.tree_util.keystr``); after an episode
  ends, the state stays at the episode's final state;
* ``actions`` ``[L, T, N]`` (``[L, T, N, A]`` continuous), ``rewards``
  ``[L, T, N]`` (0 after the end);
* ``distance`` ``[L, T]`` float32: ``env.distance_to_goal`` of each stored state;
* ``final_distance`` ``[L]``: that of the state after the last step;
* ``length`` ``[L]`` int32: the steps each episode took, up to the step that first reached the
  goal (``distance_to_goal <= goal_tolerance``; a world may play on after it);
* ``meta``: JSON of the world id, its options, the marlax version, what played
  (``script:NAME`` or ``run:PATH``) and the state's leaf paths.

:func:`load` refuses, in one line, a file recorded for another world id, other
options or another state layout.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import inspect
import io
import json
import os
import pathlib
import typing
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from marlax.envs.core import MultiAgentEnv, env_class, env_options, wrapper_options
from marlax.envs.scripted import script
from marlax.envs.wrappers import tree_select
from marlax.errors import MarlaxError
from marlax.fields import coerce
from marlax.files import atomic_write

FORMAT = 1


def marlax_version() -> str:
    try:
        return importlib.metadata.version("marlax")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


@dataclasses.dataclass(frozen=True)
class Actor:
    """What plays the recorded episodes: ``act(key, obs [N, D], state, carry, first []) ->
    (actions, carry)``, its initial ``carry`` and a provenance label ``by``."""

    act: Callable[..., tuple[jax.Array, Any]]
    carry: Any
    by: str


def script_actor(env: MultiAgentEnv, name: str = "") -> Actor:
    """The world's demonstration script (``env.demo_script``), or the script ``name``."""
    name = name or env.demo_script
    if not name:
        raise MarlaxError(f"{env.spec.name} has no demonstration script; record with --by RUN instead")
    chosen = script(name, env)

    def act(key, obs, state, carry, first):
        entities = env.entities(state) if chosen.needs_entities else None
        if chosen.needs_state:
            entities = state  # the script reads the world's state itself
        return chosen.act(key, env, obs, env.action_mask(state), entities), carry

    return Actor(act, jnp.zeros((0,)), f"script:{name}")


def policy_actor(env: MultiAgentEnv, policy: Any, params: Any, greedy: bool, by: str) -> Actor:
    """A trained policy (``marlax.policy.load``'s, one seed's ``params``) as the actor."""
    space = env.spec.action_spaces[0]

    def act(key, obs, state, carry, first):
        entities = env.entities(state) if policy.needs_entities else None
        mask = env.action_mask(state)
        action, carry = policy.act(
            params["actor"], key, obs, mask, carry, first, greedy=greedy, entities=entities
        )
        return (action if env.spec.discrete else jnp.clip(action, space.low, space.high)), carry

    return Actor(act, policy.initial_carry(), by)


@dataclasses.dataclass(frozen=True)
class Demos:
    """Demonstrations in memory (numpy arrays; shapes in the module docstring)."""

    env_id: str
    options: dict[str, Any]
    version: str
    by: str
    states: Any
    actions: np.ndarray
    rewards: np.ndarray
    distance: np.ndarray
    final_distance: np.ndarray
    length: np.ndarray

    @property
    def num_episodes(self) -> int:
        return int(self.length.shape[0])

    @property
    def limit(self) -> int:
        """``T``, the padded length (the world's episode limit)."""
        return int(self.distance.shape[1])


def record(
    env: MultiAgentEnv, actor: Actor, episodes: int, key: jax.Array, env_id: str, options: dict[str, Any]
) -> Demos:
    """Play ``episodes`` episodes of ``env`` (``marlax.make(env_id, **options)``) by ``actor``, in
    parallel for the episode limit, and keep what the module docstring lists."""
    limit = env.spec.episode_limit
    if limit <= 0:
        raise MarlaxError(f"{env.spec.name} has no episode limit; demonstrations are padded to one")
    jax.eval_shape(env.distance_to_goal, jax.eval_shape(env.reset, key)[1])  # one line if it has none

    def one(key):
        reset_key, key = jax.random.split(key)
        obs, state = env.reset(reset_key)

        def body(carry, step_key):
            obs, state, actor_carry, alive, length = carry
            act_key, env_key = jax.random.split(step_key)
            action, actor_carry = actor.act(act_key, obs, state, actor_carry, length == 0)
            next_obs, next_state, reward, terminated, truncated, _ = env.step(env_key, state, action)
            out = (state, action, reward * alive, env.distance_to_goal(state))
            keep = alive > 0  # after the end the state stays the final one
            state = tree_select(keep, next_state, state)
            obs = jnp.where(keep, next_obs, obs)
            length = length + alive.astype(jnp.int32)
            # A demonstration ends where it first reaches the goal (a full match plays on after a
            # goal; the curriculum's starts count back from the goal, not from the final whistle).
            reached = env.distance_to_goal(next_state) <= env.goal_tolerance
            alive = alive * (1.0 - (jnp.logical_or(terminated, truncated) | reached))
            return (obs, state, actor_carry, alive, length), out

        init = (obs, state, actor.carry, jnp.ones(()), jnp.zeros((), jnp.int32))
        (_, final, _, _, length), (states, actions, rewards, distance) = jax.lax.scan(
            body, init, jax.random.split(key, limit)
        )
        return states, actions, rewards, distance, env.distance_to_goal(final), length

    out = jax.device_get(jax.jit(jax.vmap(one))(jax.random.split(key, episodes)))
    states, actions, rewards, distance, final_distance, length = out
    return Demos(
        env_id,
        dict(options),
        marlax_version(),
        actor.by,
        states,
        np.asarray(actions),
        np.asarray(rewards, np.float32),
        np.asarray(distance, np.float32),
        np.asarray(final_distance, np.float32),
        np.asarray(length, np.int32),
    )


def _leaves(tree: Any) -> list[tuple[str, Any]]:
    return [
        (jax.tree_util.keystr(path), leaf) for path, leaf in jax.tree_util.tree_flatten_with_path(tree)[0]
    ]


def save(demos: Demos, path: str | os.PathLike) -> pathlib.Path:
    """Write ``demos`` to ``path`` atomically (a temporary file in the same folder, then a rename)."""
    path = pathlib.Path(path)
    if not path.parent.is_dir():
        raise MarlaxError(f"cannot write {str(path)!r}: folder {str(path.parent)!r} does not exist")
    leaves = _leaves(demos.states)
    meta = {
        "format": FORMAT,
        "env": demos.env_id,
        "options": demos.options,
        "marlax": demos.version,
        "by": demos.by,
        "episodes": demos.num_episodes,
        "episode_limit": demos.limit,
        "state": [name for name, _ in leaves],
    }
    arrays = {f"state/{name}": np.asarray(leaf) for name, leaf in leaves}
    arrays.update(
        actions=demos.actions,
        rewards=demos.rewards,
        distance=demos.distance,
        final_distance=demos.final_distance,
        length=demos.length,
        meta=np.asarray(json.dumps(meta, default=repr)),
    )
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    atomic_write(path, buffer.getvalue())
    return path


def canonical_options(env_id: str, options: dict[str, Any]) -> str:
    """``options`` of ``env_id`` as the world receives them (defaults filled in, values coerced to
    their annotations), as JSON: equal exactly when the options build the same world."""
    params = env_options(env_id)
    hints = typing.get_type_hints(env_class(env_id).__init__)
    generic = wrapper_options()
    out = {k: p.default for k, p in params.items() if p.default is not inspect.Parameter.empty}
    for key, value in options.items():
        if key in params:
            out[key] = coerce(value, hints.get(key, Any), f"{env_id} option {key}")
        elif key in generic:
            out[key] = coerce(value, generic[key].annotation, f"{env_id} option {key}")
        else:
            out[key] = value
    return json.dumps(out, sort_keys=True, default=repr)


def load(path: str | os.PathLike, env_id: str, options: dict[str, Any], env: MultiAgentEnv) -> Demos:
    """The demonstrations in ``path``, checked against the world they are for: ``env``, built as
    ``marlax.make(env_id, **options)``. Another world id, other options or another state layout
    is a one-line :class:`~marlax.errors.MarlaxError`."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise MarlaxError(
            f"demonstrations file {str(path)!r} does not exist; record one with `marlax demos record`"
        )
    try:
        data = np.load(path, allow_pickle=False)
        meta = json.loads(str(data["meta"]))
    except (OSError, ValueError, KeyError) as err:
        raise MarlaxError(f"{str(path)!r} is not a demonstrations file ({type(err).__name__})") from None
    if meta.get("format") != FORMAT:
        raise MarlaxError(
            f"{str(path)!r} has demonstrations format {meta.get('format')!r}; this marlax reads {FORMAT}"
        )
    if meta["env"] != env_id:
        raise MarlaxError(f"{str(path)!r} holds demonstrations of {meta['env']}, not of {env_id}")
    if canonical_options(meta["env"], meta["options"]) != canonical_options(env_id, options):
        raise MarlaxError(
            f"{str(path)!r} was recorded with options {meta['options']}, not {dict(options)}; record it again"
        )
    like = jax.eval_shape(env.reset, jax.random.PRNGKey(0))[1]
    names, leaves = zip(*_leaves(like), strict=True) if _leaves(like) else ((), ())
    episodes, limit = int(meta["episodes"]), int(meta["episode_limit"])
    if list(names) != meta["state"]:
        raise MarlaxError(f"{str(path)!r} stores another state layout than {env_id}'s: {meta['state']}")
    arrays = []
    for name, leaf in zip(names, leaves, strict=True):
        value = data[f"state/{name}"]
        if value.shape != (episodes, limit, *leaf.shape):
            raise MarlaxError(
                f"{str(path)!r}: state {name} has shape {value.shape}, {env_id} needs "
                f"{(episodes, limit, *leaf.shape)}"
            )
        arrays.append(value.astype(leaf.dtype))
    states = jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(like), arrays)
    return Demos(
        meta["env"],
        meta["options"],
        meta["marlax"],
        meta["by"],
        states,
        data["actions"],
        data["rewards"],
        data["distance"],
        data["final_distance"],
        data["length"],
    )
