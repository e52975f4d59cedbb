"""The environment contract: spaces, static spec, base class and registry.

Every marlax environment is a pure function of explicit state:

* ``env.reset(key) -> (obs [N, D], state)``
* ``env.step(key, state, actions) -> (obs [N, D], state, reward [N],
  terminated [], truncated [], info)`` where ``actions`` is ``[N]`` int32 for
  discrete action spaces and ``[N, A]`` float32 for continuous ones.

``terminated`` and ``truncated`` are team-level boolean scalars and are never
merged: learners bootstrap on truncation and not on termination. ``info`` holds
arrays only. Heterogeneous agents are padded to the largest observation and
action sizes (``spec.obs_dim``, ``spec.action_dim``); ``action_mask`` marks the
actions an agent really has. Environments never call ``jit``: callers compile.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import re
import typing
from collections.abc import Mapping
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from marlax.errors import MarlaxError, suggest
from marlax.fields import coerce


@dataclasses.dataclass(frozen=True)
class Discrete:
    """A discrete action space with ``n`` actions ``0..n-1``."""

    n: int


@dataclasses.dataclass(frozen=True)
class Box:
    """A continuous space of shape ``shape`` bounded by ``[low, high]``."""

    low: float
    high: float
    shape: tuple[int, ...]


Space = Discrete | Box


@dataclasses.dataclass(frozen=True)
class EnvSpec:
    """Static facts about an environment, known before any state exists.

    Attributes:
        name: registered id, e.g. ``"simple_spread-v3"``.
        num_agents: N, the length of the agent axis.
        obs_sizes: each agent's true observation size (``len == N``).
        action_spaces: each agent's action space (``len == N``).
        agent_types: ground-truth group of each agent (colour, level, role);
            used only by evaluation and the oracle sharing scheme.
        episode_limit: steps after which an episode is truncated (0: never).
        shared_reward: whether every agent receives the same reward.
        state_dim: size of ``global_state(state)``, the centralised critic input.
        terminates: whether an episode can end before its time limit (LBF's
            last food item, coverage's last tile, a collision); copies of a
            world that never does, started together, end together.
    """

    name: str
    num_agents: int
    obs_sizes: tuple[int, ...]
    action_spaces: tuple[Space, ...]
    agent_types: tuple[int, ...]
    episode_limit: int
    shared_reward: bool
    state_dim: int
    terminates: bool = True

    @property
    def obs_dim(self) -> int:
        """D, the padded observation size."""
        return max(self.obs_sizes)

    @property
    def discrete(self) -> bool:
        """Whether all agents have discrete action spaces."""
        return all(isinstance(s, Discrete) for s in self.action_spaces)

    @property
    def action_dim(self) -> int:
        """A: padded number of discrete actions, or padded continuous action size."""
        if self.discrete:
            return max(s.n for s in self.action_spaces)  # type: ignore[union-attr]
        return max(int(s.shape[-1]) for s in self.action_spaces)  # type: ignore[union-attr]

    @property
    def action_sizes(self) -> tuple[int, ...]:
        """Each agent's true number of actions (discrete) or action size (continuous)."""
        return tuple(s.n if isinstance(s, Discrete) else int(s.shape[-1]) for s in self.action_spaces)

    @property
    def num_types(self) -> int:
        """Number of distinct ``agent_types``."""
        return len(set(self.agent_types))


@struct.dataclass
class Entities:
    """Graph view of a state, for graph and equivariant networks: ``E`` entities,
    the first ``N`` of them the agents (entity ``i < N`` is agent ``i``).

    Attributes:
        pos: positions ``[E, 2]`` float32, in the world's own coordinates
            (each world's ``entities`` says which).
        vel: velocities ``[E, 2]`` float32 (zeros in grid worlds).
        kind: entity type id ``[E]`` int32 (documented per world).
        feat: per-entity features ``[E, F]`` float32 (``F`` may be 0; documented per world).
        present: ``[E]`` bool, False for an entity the state does not hold now
            (eaten food, say), whose other fields are then meaningless.
    """

    pos: jax.Array
    vel: jax.Array
    kind: jax.Array
    feat: jax.Array
    present: jax.Array

    @classmethod
    def build(
        cls,
        pos: jax.Array,
        kind: Any,
        vel: jax.Array | None = None,
        feat: jax.Array | None = None,
        present: jax.Array | None = None,
    ) -> Entities:
        """Fill the defaults: zero velocities, no features, every entity present."""
        pos = jnp.asarray(pos, jnp.float32)
        e = pos.shape[0]
        return cls(
            pos=pos,
            vel=jnp.zeros_like(pos) if vel is None else jnp.asarray(vel, jnp.float32),
            kind=jnp.asarray(kind, jnp.int32),
            feat=jnp.zeros((e, 0), jnp.float32) if feat is None else jnp.asarray(feat, jnp.float32),
            present=jnp.ones((e,), jnp.bool_) if present is None else jnp.asarray(present, jnp.bool_),
        )


@struct.dataclass
class EnvState:
    """Base of every environment state: the step count within the episode ``[]``."""

    step: jax.Array


METRIC_KINDS = {
    "rate": "rate per episode",
    "total": "total per episode",
    "mean": "per-step mean",
}
"""How evaluation reduces a scalar ``info`` metric over an episode: ``rate``, an event (1 when it
fired at any step, so its mean over episodes is the fraction of episodes in which it did);
``total``, summed over the episode's steps; ``mean``, averaged over them (the default)."""


class MultiAgentEnv:
    """Base class of all environments (see module docstring for the contract)."""

    spec: EnvSpec
    metric_kinds: Mapping[str, str] = {}
    """``{info metric: kind}`` (:data:`METRIC_KINDS`); a metric not listed is a per-step mean."""

    def reset(self, key: jax.Array) -> tuple[jax.Array, Any]:
        """Start an episode: ``(obs [N, D], state)``."""
        raise TypeError(f"{type(self).__name__} must define reset")

    def step(self, key: jax.Array, state: Any, actions: jax.Array):
        """Advance one step: ``(obs, state, reward [N], terminated, truncated, info)``."""
        raise TypeError(f"{type(self).__name__} must define step")

    @property
    def num_agents(self) -> int:
        return self.spec.num_agents

    def action_mask(self, state: Any) -> jax.Array:
        """``[N, A]`` bool: True where an agent really has that action.

        The default masks only the padding of heterogeneous action spaces.
        """
        sizes = jnp.asarray(self.spec.action_sizes)
        return jnp.arange(self.spec.action_dim)[None, :] < sizes[:, None]

    def global_state(self, state: Any) -> jax.Array:
        """``[S]`` centralised-critic input; by default the flattened joint observation."""
        return self.observe(state).reshape(-1)

    def observe(self, state: Any) -> jax.Array:
        """``[N, D]`` observation of ``state`` (the one ``step`` returned with it)."""
        raise TypeError(f"{type(self).__name__} must define observe")

    def entities(self, state: Any) -> Entities:
        """Positions and features of the entities of ``state`` (graph/equivariant networks)."""
        raise TypeError(f"{type(self).__name__} does not expose entities")

    def render(self, state: Any, ax: Any) -> None:
        """Draw one frame of ``state`` on a matplotlib ``ax``."""
        raise TypeError(f"{type(self).__name__} has no renderer")

    goal_tolerance: float = 0.0
    """A state at most this far from the goal (:meth:`distance_to_goal`) has reached it."""
    demo_script: str = ""
    """The script (:data:`marlax.envs.scripted.SCRIPTS`) that records this world's demonstrations."""

    def distance_to_goal(self, state: Any) -> jax.Array:
        """``[]`` float32, at least 0: how far ``state`` is from the world's goal (0 when reached);
        backward curricula (:mod:`marlax.curriculum`) weigh and order start states by it."""
        raise MarlaxError(
            f"{self.spec.name} offers no curriculum: it defines no distance of a state to its goal"
        )

    def start_from(self, state: Any) -> tuple[jax.Array, Any]:
        """``(obs [N, D], state)``: an episode that starts in a given (recorded or built) ``state``,
        its step count set to 0: the reset into a state that backward curricula start from."""
        raise MarlaxError(
            f"{self.spec.name} offers no curriculum: it cannot start an episode in a given state"
        )

    @property
    def unwrapped(self) -> MultiAgentEnv:
        return self


@dataclasses.dataclass(frozen=True)
class _Entry:
    entry: str
    defaults: Mapping[str, Any]
    description: str
    metric_kinds: Mapping[str, str] = dataclasses.field(default_factory=dict)


_REGISTRY: dict[str, _Entry] = {}


def register(
    env_id: str,
    entry: str,
    description: str = "",
    metric_kinds: Mapping[str, str] | None = None,
    **defaults: Any,
) -> None:
    """Register ``env_id`` as the lazily imported ``"module:Class"`` with default options.

    ``metric_kinds`` adds to (or replaces) the class's :attr:`MultiAgentEnv.metric_kinds` for this id.
    """
    unknown = sorted(set((metric_kinds or {}).values()) - set(METRIC_KINDS))
    if unknown:
        raise MarlaxError(f"{env_id}: unknown metric kind {unknown[0]!r}; allowed: {', '.join(METRIC_KINDS)}")
    _REGISTRY[env_id] = _Entry(entry, dict(defaults), description, dict(metric_kinds or {}))


def metric_kinds(env_id: str) -> dict[str, str]:
    """``{metric: kind}`` (:data:`METRIC_KINDS`) of what evaluation reports for ``env_id``'s worlds: its
    ``info`` metrics as declared, and its ``episode_rates`` indicators (rates per episode)."""
    cls = env_class(env_id)
    rates = {name: "rate" for name in getattr(cls, "episode_rates", {})}
    return {**cls.metric_kinds, **_REGISTRY[env_id].metric_kinds, **rates}


_FAMILIES: dict[str, str] = {}  # id prefix -> "module:function" that registers the family's ids
_FAMILIES_LOADED: set[str] = set()


def register_family(prefix: str, hook: str) -> None:
    """Let the ids starting with ``prefix`` be registered by ``hook``, a lazily imported
    ``"module:function"`` that calls :func:`register` for each of them.

    The registry calls the hook the first time an id with the prefix is looked up or every id
    is listed (:func:`registered`), so a family of optional worlds (JaxMARL's, in
    ``marlax.interop``) joins the registry without ``envs`` importing the package that
    defines it.
    """
    _FAMILIES[prefix] = hook


def _load_families(env_id: str | None = None) -> None:
    """Call the hooks of the families ``env_id`` may belong to (all of them for ``None``)."""
    for prefix, hook in list(_FAMILIES.items()):
        if prefix in _FAMILIES_LOADED or (env_id is not None and not env_id.startswith(prefix)):
            continue
        _FAMILIES_LOADED.add(prefix)
        module, name = hook.split(":")
        getattr(importlib.import_module(module), name)()


def registered() -> dict[str, str]:
    """``{env_id: description}`` of every registered environment."""
    _load_builtin()
    _load_families()
    return {k: v.description for k, v in sorted(_REGISTRY.items())}


def env_class(env_id: str) -> type[MultiAgentEnv]:
    """The class behind ``env_id`` (imported on first use)."""
    _load_builtin()
    if env_id not in _REGISTRY:
        _load_families(env_id)
    if env_id not in _REGISTRY:
        _load_families()  # every id, for the close matches
        raise MarlaxError(f"unknown environment {env_id!r}{suggest(env_id, _REGISTRY)}; see `marlax envs`")
    module, name = _REGISTRY[env_id].entry.split(":")
    return getattr(importlib.import_module(module), name)


def env_options(env_id: str) -> dict[str, inspect.Parameter]:
    """The options ``make(env_id, ...)`` accepts, as constructor parameters with the id's defaults.

    A default the id registers (e.g. ``version=4`` for ``simple_spread-v4``) replaces the constructor's.
    """
    params = inspect.signature(env_class(env_id).__init__).parameters
    kinds = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    defaults = _REGISTRY[env_id].defaults
    return {
        k: p.replace(default=defaults[k]) if k in defaults else p
        for k, p in params.items()
        if k != "self" and p.kind in kinds
    }


_ARG_SECTION = re.compile(r"^(?:Args|Options):[ \t]*\n((?:[ \t]+\S.*\n?|[ \t]*\n)*)", re.M)
_ARG_LINE = re.compile(r"^[ \t]+(\w+)(?: \([^)]*\))?:[ \t]*(.*)$")


def option_docs(env_id: str) -> dict[str, str]:
    """``{option: one-line description}`` of ``env_id``'s options, from the world's own docs.

    A world documents its options in an ``Args:`` (or ``Options:``) section of its constructor's
    docstring, or of its class docstring, one ``name: text`` entry per option (Google style;
    continuation lines are indented further, and joined). Base classes are read too, the most
    derived first. Options without an entry are missing from the result.
    """
    out: dict[str, str] = {}
    for klass in env_class(env_id).__mro__:
        init = klass.__dict__.get("__init__")
        for text in (getattr(init, "__doc__", None), klass.__dict__.get("__doc__")):
            for name, entry in _arg_entries(inspect.cleandoc(text or "")).items():
                out.setdefault(name, entry)
    return out


def _arg_entries(text: str) -> dict[str, str]:
    entries: dict[str, list[str]] = {}
    for section in _ARG_SECTION.finditer(text):
        lines = section.group(1).splitlines()
        indent = min((len(x) - len(x.lstrip()) for x in lines if x.strip()), default=0)
        current = None
        for line in lines:
            match = _ARG_LINE.match(line)
            if match and len(line) - len(line.lstrip()) == indent:
                current = entries.setdefault(match.group(1), [match.group(2)])
            elif current is not None and line.strip():
                current.append(line.strip())
    return {name: " ".join(w for w in words if w).rstrip(".") for name, words in entries.items()}


@dataclasses.dataclass(frozen=True)
class WrapperOption:
    """An option every world accepts through :func:`make`, applied by a wrapper module."""

    default: Any
    annotation: Any
    description: str


_WRAPPER_MODULES: list[str] = []


def register_wrappers(module: str) -> None:
    """Let ``make`` accept the options of ``module`` beside every world's own.

    ``module`` defines ``OPTIONS: dict[str, WrapperOption]``, ``prepare(cls, world_options,
    options) -> world_options`` (options a world implements itself become its own) and
    ``wrap(env, options) -> env``; modules apply in registration order, each only when one of its
    options is given.
    """
    if module not in _WRAPPER_MODULES:
        _WRAPPER_MODULES.append(module)


def wrapper_options() -> dict[str, WrapperOption]:
    """``{name: WrapperOption}`` of every registered wrapper module."""
    _load_builtin()
    out: dict[str, WrapperOption] = {}
    for module in _WRAPPER_MODULES:
        out.update(importlib.import_module(module).OPTIONS)
    return out


def make(env_id: str, **options: Any) -> MultiAgentEnv:
    """Build a registered environment; unknown ids or options raise :class:`MarlaxError`.

    Options are the world's own (its constructor's) or those of a registered wrapper module
    (:func:`register_wrappers`: observation frames and radius, control, reward shaping).
    """
    cls = env_class(env_id)
    allowed = env_options(env_id)
    generic = wrapper_options()
    merged = {**_REGISTRY[env_id].defaults}
    wrapped: dict[str, Any] = {}
    hints = typing.get_type_hints(cls.__init__)
    for key, value in options.items():
        if key in allowed:
            merged[key] = coerce(value, hints.get(key, Any), f"{env_id} option {key}")
        elif key in generic:
            wrapped[key] = coerce(value, generic[key].annotation, f"{env_id} option {key}")
        else:
            names = [*allowed, *generic]
            raise MarlaxError(
                f"unknown option {key!r} for {env_id}{suggest(key, names)}; allowed: {', '.join(names)}"
            )
    modules = [importlib.import_module(m) for m in _WRAPPER_MODULES]
    chosen = [{k: v for k, v in wrapped.items() if k in m.OPTIONS} for m in modules]
    for module, mine in zip(modules, chosen, strict=True):
        if mine:
            merged = module.prepare(cls, merged, mine)
    env = cls(**merged)
    if _REGISTRY[env_id].metric_kinds:
        env.metric_kinds = {**cls.metric_kinds, **_REGISTRY[env_id].metric_kinds}
    for module, mine in zip(modules, chosen, strict=True):
        if mine:
            env = module.wrap(env, mine)
    return env


_BUILTIN_LOADED = False


def _load_builtin() -> None:
    global _BUILTIN_LOADED
    if not _BUILTIN_LOADED:
        _BUILTIN_LOADED = True
        importlib.import_module("marlax.envs.registry")
