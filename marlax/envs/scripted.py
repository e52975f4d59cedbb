"""Agents that act by a fixed policy: the world seen by the others, and the scripts they follow.

:class:`TeamView` is a world restricted to some of its agents (the members);
the other agents act inside its ``step`` through a function of the full
observation, action mask and entities. It is the one piece behind two uses:

* the world option ``scripted`` (this module's :data:`OPTIONS`):
  ``marlax.make("simple_tag-v4", scripted=[4, 5], script="random")`` is
  simple_tag with the two prey acting uniformly at random, and the learner
  trains the four predators only (the tracking paper's cooperative setting);
* teams that learn against each other (:mod:`marlax.algos.teams`), where each
  team's learner sees a ``TeamView`` whose others act by the other teams'
  current policies.

A ``TeamView`` keeps the members' own observation and action sizes (their true
sizes, padded among the members only), their rewards, the world's global state
(the whole world, for a centralised critic) and its entities reordered so the
members come first (the contract of :class:`~marlax.envs.core.Entities`).

Scripts (:data:`SCRIPTS`), each ``(key, env, obs [N, D], mask [N, A], entities)
-> actions for all N agents``:

* ``random``: uniform over each agent's valid actions (or over its box);
* ``flee`` (particle worlds): move away from the nearest agent of another
  type, plus a pull back toward the arena when farther than 0.7 from its centre
  (without it a faster prey runs off to infinity, where mpe2 only penalises
  it). Discrete worlds take the move direction best aligned with that vector;
  continuous ones push along it.

World scripts: ``collect`` (LBF), ``cover`` (simple_spread) and ``builtin`` (football: the
built-in AI plays the agents' players; it reads the world's state, so it records demonstrations
but cannot act in a team view).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from marlax.envs.core import Entities, EnvSpec, MultiAgentEnv, WrapperOption
from marlax.envs.wrappers import Wrapper
from marlax.errors import MarlaxError

# (key, env, obs [N, D], mask [N, A], entities or None) -> actions [N] int32 or [N, A] float32
Actor = Callable[[jax.Array, MultiAgentEnv, jax.Array, jax.Array, Entities | None], jax.Array]


def random_actions(env: MultiAgentEnv, key: jax.Array, mask: jax.Array) -> jax.Array:
    """Uniform random valid actions ``[N]`` (or uniform in the box ``[N, A]``) for ``mask [N, A]``."""
    if env.spec.discrete:
        return jax.random.categorical(key, jnp.where(mask, 0.0, -jnp.inf)).astype(jnp.int32)
    space = env.spec.action_spaces[0]
    return jax.random.uniform(key, mask.shape, minval=space.low, maxval=space.high)


# The four moves of the particle worlds' discrete actions 1..4 (left, right, down, up).
_MOVES = np.asarray([[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]], np.float32)
FLEE_RANGE = 0.7  # beyond this distance from the centre a fleeing agent is pulled back


def flee_actions(env: MultiAgentEnv, entities: Entities) -> jax.Array:
    """Every agent's action away from the nearest agent of another type (see the module docstring)."""
    n = env.spec.num_agents
    pos = entities.pos[:n]  # [N, 2]
    types = np.asarray(env.spec.agent_types)
    diff = pos[:, None, :] - pos[None, :, :]  # [N, N, 2]: from each other agent to me
    dist = jnp.sqrt(jnp.sum(diff * diff, axis=-1))  # [N, N]
    rivals = jnp.asarray(types[:, None] != types[None, :])
    nearest = jnp.argmin(jnp.where(rivals, dist, jnp.inf), axis=1)  # [N]
    away = jnp.take_along_axis(diff, nearest[:, None, None], axis=1)[:, 0]  # [N, 2]
    away = away / jnp.maximum(jnp.linalg.norm(away, axis=-1, keepdims=True), 1e-6)
    radius = jnp.linalg.norm(pos, axis=-1, keepdims=True)
    direction = away - jnp.maximum(radius - FLEE_RANGE, 0.0) * 5.0 * pos / jnp.maximum(radius, 1e-6)
    world = env.unwrapped
    if env.spec.discrete:
        return (1 + jnp.argmax(direction @ _MOVES.T, axis=-1)).astype(jnp.int32)
    unit = direction / jnp.maximum(jnp.max(jnp.abs(direction), axis=-1, keepdims=True), 1e-6)
    if getattr(world, "force_actions", False):
        return unit
    pos_part, neg_part = jnp.maximum(unit, 0.0), jnp.maximum(-unit, 0.0)
    zero = jnp.zeros_like(unit[:, :1])
    return jnp.concatenate([zero, neg_part[:, :1], pos_part[:, :1], neg_part[:, 1:], pos_part[:, 1:]], -1)


def _random(key, env, obs, mask, entities):
    return random_actions(env, key, mask)


def _flee(key, env, obs, mask, entities):
    return flee_actions(env, entities)


def _collect(key, env, obs, mask, entities):
    from marlax.envs.grid.lbf_script import collect_actions

    return collect_actions(key, env, mask, entities)


def _cover(key, env, obs, mask, entities):
    from marlax.envs.particle.spread_script import cover_actions

    return cover_actions(env, entities)


def _builtin(key, env, obs, mask, state):
    """Football: the built-in AI's actions for the agents' players (``Football.agent_script``);
    reads the world's state (``Script.needs_state``), unwrapped through any wrappers."""
    while env is not env.unwrapped:
        state, env = env._inner(state), env.env
    return env.agent_script(key, state)


@dataclasses.dataclass(frozen=True)
class Script:
    """A fixed policy: its actor and whether it reads the world's entities."""

    act: Actor
    needs_entities: bool
    description: str
    needs_state: bool = False
    """The actor's last argument is the world's state instead of its entities (demonstrations
    only: a team view cannot give it)."""


SCRIPTS: dict[str, Script] = {
    "random": Script(_random, False, "uniform over the valid actions"),
    "flee": Script(_flee, True, "particle worlds: away from the nearest agent of another type"),
    "collect": Script(_collect, True, "LBF: walk to the nearest food the agents can load and load it"),
    "cover": Script(_cover, True, "simple_spread: each agent heads for a landmark of its own"),
    "builtin": Script(_builtin, False, "football: the built-in AI plays the agents' players", True),
}
# The world class each world-specific script is defined for ("module:Class").
SCRIPT_WORLDS = {
    "flee": "marlax.envs.particle.world:ParticleWorld",
    "collect": "marlax.envs.grid.lbf:LevelBasedForaging",
    "cover": "marlax.envs.particle.simple_spread:SimpleSpread",
    "builtin": "marlax.envs.football.env:Football",
}


def script(name: str, env: MultiAgentEnv) -> Script:
    """The script ``name``, checked against ``env``; a one-line error names the allowed ones."""
    if name not in SCRIPTS:
        raise MarlaxError(f"unknown script {name!r}; allowed: {', '.join(SCRIPTS)}")
    if name in SCRIPT_WORLDS:
        import importlib

        module, cls = SCRIPT_WORLDS[name].split(":")
        if not isinstance(env.unwrapped, getattr(importlib.import_module(module), cls)):
            raise MarlaxError(f"script {name!r} is defined for {cls} worlds, not {env.spec.name}")
    return SCRIPTS[name]


def check_members(members: Any, spec: EnvSpec, what: str) -> tuple[int, ...]:
    """``members`` as a tuple of distinct agent indices of ``spec``'s world, else a one-line error."""
    members = tuple(int(i) for i in members)
    bad = [i for i in members if not 0 <= i < spec.num_agents]
    if bad:
        raise MarlaxError(
            f"{what}: agent {bad[0]} does not exist; {spec.name} has agents 0..{spec.num_agents - 1}"
        )
    if len(set(members)) != len(members):
        raise MarlaxError(f"{what} names an agent twice: {list(members)}")
    if not members:
        raise MarlaxError(f"{what} names no agent")
    return members


@struct.dataclass
class TeamViewState:
    """The world's state (``inner``) and its last full observation ``obs [N, D]``, which the
    others act on."""

    inner: Any
    obs: jax.Array


class TeamView(Wrapper):
    """World ``env`` as its ``members`` see it; the other agents act by ``others`` (see the module
    docstring). ``others(key, obs [N, D], mask [N, A], entities) -> actions for all N`` (the
    members' entries are replaced by their own actions); ``others_need_entities``: pass the
    world's entities to it (else None)."""

    def __init__(
        self,
        env: MultiAgentEnv,
        members: tuple[int, ...],
        others: Callable[[jax.Array, jax.Array, jax.Array, Entities | None], jax.Array] | None,
        others_need_entities: bool = False,
    ):
        super().__init__(env)
        spec = env.spec
        self.members = check_members(members, spec, "team")
        if len(self.members) == spec.num_agents:
            raise MarlaxError(
                f"a team of all {spec.num_agents} agents leaves nobody to act for: train them directly"
            )
        pick = lambda xs: tuple(xs[i] for i in self.members)  # noqa: E731
        self.spec = dataclasses.replace(
            spec,
            num_agents=len(self.members),
            obs_sizes=pick(spec.obs_sizes),
            action_spaces=pick(spec.action_spaces),
            agent_types=pick(spec.agent_types),
        )
        self.others = others
        self.others_need_entities = bool(others_need_entities)
        self._index = np.asarray(self.members)
        rest = [i for i in range(spec.num_agents) if i not in self.members]
        self._order = np.asarray([*self.members, *rest])  # members first, then the other agents

    def _inner(self, state: TeamViewState) -> Any:
        return state.inner

    def view(self, obs: jax.Array) -> jax.Array:
        """The members' rows of a full observation ``[N, D]``, cut to their own padded size."""
        return obs[self._index, : self.spec.obs_dim]

    def reset(self, key):
        obs, inner = self.env.reset(key)
        return self.view(obs), TeamViewState(inner, obs)

    def step(self, key, state, actions):
        if self.others is None:
            raise MarlaxError("this team view was built without the other agents' policy")
        others_key, env_key = jax.random.split(key)
        mask = self.env.action_mask(state.inner)
        entities = self.env.entities(state.inner) if self.others_need_entities else None
        full = self.others(others_key, state.obs, mask, entities)
        if self.env.spec.discrete:
            full = full.astype(jnp.int32).at[self._index].set(actions.astype(jnp.int32))
        else:
            pad = full.shape[-1] - actions.shape[-1]
            mine = jnp.pad(actions.astype(full.dtype), ((0, 0), (0, pad)))
            full = full.at[self._index].set(mine)
        obs, inner, reward, terminated, truncated, info = self.env.step(env_key, state.inner, full)
        return self.view(obs), TeamViewState(inner, obs), reward[self._index], terminated, truncated, info

    def action_mask(self, state):
        return self.env.action_mask(state.inner)[self._index, : self.spec.action_dim]

    def observe(self, state):
        return self.view(self.env.observe(state.inner))

    def entities(self, state):
        return jax.tree_util.tree_map(lambda x: reorder(x, self._order), self.env.entities(state.inner))


def reorder(x: jax.Array, order: np.ndarray) -> jax.Array:
    """``x [E, ...]`` with its first ``len(order)`` rows (the agents) taken in ``order``."""
    return jnp.concatenate([x[order], x[len(order) :]], axis=0)


def scripted_view(env: MultiAgentEnv, agents: tuple[int, ...], name: str) -> TeamView:
    """``env`` for every agent but ``agents``, which act by the script ``name``."""
    chosen = script(name, env)
    if chosen.needs_state:
        raise MarlaxError(
            f"script {name!r} records demonstrations only; football's own option controlled leaves "
            "the other players to the built-in AI"
        )
    agents = check_members(agents, env.spec, "scripted")
    members = tuple(i for i in range(env.spec.num_agents) if i not in agents)
    if not members:
        raise MarlaxError(f"scripted names every agent of {env.spec.name}: that leaves nobody to learn")

    def others(key, obs, mask, entities):
        return chosen.act(key, env, obs, mask, entities)

    return TeamView(env, members, others, chosen.needs_entities)


OPTIONS = {
    "scripted": WrapperOption(
        (), tuple[int, ...], "agents (indices) that act by a fixed script instead of learning"
    ),
    "script": WrapperOption(
        "random", str, "the scripted agents' policy: random, flee, collect (LBF), cover (simple_spread)"
    ),
}


def prepare(cls: type, world: dict[str, Any], options: dict[str, Any]) -> dict[str, Any]:
    """Scripted agents need nothing of the world's constructor."""
    return world


def wrap(env: MultiAgentEnv, options: dict[str, Any]) -> MultiAgentEnv:
    """``env`` without the ``scripted`` agents, who act by ``script``."""
    agents = tuple(options.get("scripted", ()))
    if not agents:
        raise MarlaxError("script is set but scripted names no agent; e.g. scripted=[4, 5]")
    return scripted_view(env, agents, str(options.get("script", "random")))
