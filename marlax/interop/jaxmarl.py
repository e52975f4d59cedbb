"""JaxMARL's worlds behind marlax's environment contract (optional extra: ``pip install "marlax[jaxmarl]"``).

:func:`make` (``make("SMAX-3s5z")``, ``make("MPE_simple_spread_v3", num_agents=4)``, or any
other name in JaxMARL's registry) and :func:`adapt` (an already built JaxMARL environment)
return a :class:`JaxMARLWorld`: a pure, vmappable marlax world whose ``reset`` and ``step``
call JaxMARL's own ``reset`` and ``step_env`` (no copy of its rules, no auto-reset inside).
:func:`register_worlds` adds ``jaxmarl/...`` ids to marlax's registry, so that
``marlax.make("jaxmarl/SMAX-3s5z")`` and every learner, network and sharing scheme run on
them. Without jaxmarl installed, building one raises a one-line ``MarlaxError`` naming the
extra; this module itself imports without it.

Contract mapping (every adapted world):

* agent axis: JaxMARL's agents in its own order (names in ``world.agent_names``);
  observations ``[N, D]`` float32, each agent's vector padded with zeros to the largest
  size; actions ``[N]`` int32 (discrete) or ``[N, A]`` float32 (continuous, each agent
  reads its first ``A_i`` values), handed to JaxMARL as its per-agent dict;
* ``action_mask`` ``[N, A]``: JaxMARL's ``get_avail_actions`` where the world defines it
  (SMAX), else only the padding of heterogeneous action spaces is masked;
* ``agent_types``: SMAX unit types; elsewhere each distinct (JaxMARL agent class,
  observation size, action space) is one type (MPE speaker and listener are two types,
  simple_tag's adversaries and good agents are two);
* ``global_state``: SMAX's ``get_world_state``; elsewhere the concatenation of every
  agent's true-size observation;
* state: :class:`JaxMARLState` (``step`` ``[]`` int32, the steps taken in this episode, and
  ``world``, JaxMARL's own state, unchanged);
* termination: JaxMARL signals one ``done``; the adapter keeps ``terminated`` and
  ``truncated`` apart. SMAX: terminated when one side has no unit alive (won, lost, or
  both sides wiped out in one step: a draw), truncated when the time limit ended the
  episode with both sides standing. MPE: never terminated; truncated at the limit.
  Other worlds: an episode that ends once ``step >= max_steps`` is truncated, any other
  end terminated.
* episode length: JaxMARL's MPE and SMAX test ``step >= max_steps`` *before* counting the
  step, so their episodes last ``max_steps + 1`` steps (26 for MPE's default 25, where
  mpe2 and marlax's ``simple_spread-v3`` stop after 25); ``spec.episode_limit`` is that
  true length.

SMAX (:class:`SMAXWorld`): the learners control the allies; the enemies follow JaxMARL's
heuristic policy (``HeuristicEnemySMAX``: attack the closest enemy in range, else advance),
as SMAC's built-in AI does. The reward is JaxMARL's allied team reward (enemy health lost,
normalised, plus ``won_battle_bonus`` on a win), the same for every ally
(``spec.shared_reward``). ``info["battle_won"]`` is 1.0 on the step the allies win. Dead
allies stay on the agent axis (their observation is zero, only "stop" is available), as in
SMAC. Time: a SMAX step is 8 world steps of 1/16 s; JaxMARL's default limit of 100 steps is
kept for every map (SMAC's per-map limits count SC2 game loops and do not transfer).
``entities``: every unit, allies first (the agents, always present, dead or alive), then
the enemies (present while alive); ``kind`` is the unit type (0 marine, 1 marauder,
2 stalker, 3 zealot, 4 zergling, 5 hydralisk) plus 6 for enemies; ``feat`` ``[U, 4]``:
health fraction, weapon cooldown fraction, alive, team (0 ally, 1 enemy); positions in map
units (0..32).

SMAC maps registered (:data:`SMAX_MAPS`): every SMAC map made only of SMAX's six unit
types, on SMAX's open 32x32 square: 3m, 8m, 25m, 5m_vs_6m, 8m_vs_9m, 10m_vs_11m,
27m_vs_30m, 2m_vs_1z, 2s3z, 3s5z, 3s5z_vs_3s6z, 3s_vs_3z, 3s_vs_4z, 3s_vs_5z and 6h_vs_8z.
Of the maps of the MAST paper (8m, 1c3s5z, MMM, 25m, 2c_vs_64zg, 3s5z, 8m_vs_9m,
10m_vs_11m, MMM2) SMAX expresses 8m, 25m, 3s5z, 8m_vs_9m and 10m_vs_11m. It cannot express:

* MMM and MMM2: their medivacs heal allies. SMAX has no medivac, and its only
  interaction is an attack that lowers an *enemy's* health: no unit can target, let alone
  heal, its own side;
* 1c3s5z and 2c_vs_64zg: colossi are not SMAX units. A colossus's beam damages every
  unit in a line (SMAX attacks hit one target) and it walks up and down cliffs, which
  2c_vs_64zg is built around, while SMAX's map is a flat square with no terrain.

Unit stats are SMAX's (protoss shields folded into health: a stalker has 160, a zealot 150).
Also not registered: corridor (its units exist, but the map is a narrow corridor and SMAX
has no terrain) and maps with banelings or spine crawlers (not SMAX units). SMACv2-style
maps (random unit types per episode) have no fixed ``agent_types`` and are not registered.

MPE (:class:`MPEWorld`): ``MPE_simple_spread_v3``, ``MPE_simple_tag_v3`` and
``MPE_simple_speaker_listener_v4`` are registered; any other JaxMARL MPE scenario goes
through :func:`make`. ``entities``: JaxMARL's entities (agents first, then landmarks), kind
0 agent and 1 landmark, ``feat`` ``[E, 1]`` the radius.
"""

from __future__ import annotations

import inspect
import io
import sys
import typing
from typing import Any, Literal

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from marlax.envs.core import (
    Box,
    Discrete,
    Entities,
    EnvSpec,
    EnvState,
    MultiAgentEnv,
    Space,
    coerce,
    register,
)
from marlax.errors import MarlaxError, suggest

EXTRA = 'pip install "marlax[jaxmarl]"'

UNIT_TYPES = ("marine", "marauder", "stalker", "zealot", "zergling", "hydralisk")
"""SMAX's unit types, in the order of its unit type index."""

_M, _MM, _S, _Z, _ZG, _H = range(6)

SMAX_MAPS: dict[str, tuple[tuple[tuple[int, int], ...], tuple[tuple[int, int], ...]]] = {
    # map: ((unit type, count), ...) of the allies, then of the enemies, in SMAC's order.
    "3m": (((_M, 3),), ((_M, 3),)),
    "8m": (((_M, 8),), ((_M, 8),)),
    "25m": (((_M, 25),), ((_M, 25),)),
    "5m_vs_6m": (((_M, 5),), ((_M, 6),)),
    "8m_vs_9m": (((_M, 8),), ((_M, 9),)),
    "10m_vs_11m": (((_M, 10),), ((_M, 11),)),
    "27m_vs_30m": (((_M, 27),), ((_M, 30),)),
    "2m_vs_1z": (((_M, 2),), ((_Z, 1),)),
    "2s3z": (((_S, 2), (_Z, 3)), ((_S, 2), (_Z, 3))),
    "3s5z": (((_S, 3), (_Z, 5)), ((_S, 3), (_Z, 5))),
    "3s5z_vs_3s6z": (((_S, 3), (_Z, 5)), ((_S, 3), (_Z, 6))),
    "3s_vs_3z": (((_S, 3),), ((_Z, 3),)),
    "3s_vs_4z": (((_S, 3),), ((_Z, 4),)),
    "3s_vs_5z": (((_S, 3),), ((_Z, 5),)),
    "6h_vs_8z": (((_H, 6),), ((_Z, 8),)),
}

UNEXPRESSIBLE_MAPS = {
    "MMM": "its medivac heals allies; SMAX has no medivac and no unit can target its own side",
    "MMM2": "its medivacs heal allies; SMAX has no medivac and no unit can target its own side",
    "1c3s5z": "colossi are not SMAX units (a colossus's beam hits every unit in a line)",
    "2c_vs_64zg": "colossi are not SMAX units, and its cliffs have no counterpart on SMAX's flat square",
    "corridor": "the map is a narrow corridor and SMAX has no terrain",
    "2s_vs_1sc": "spine crawlers are not SMAX units",
    "so_many_baneling": "banelings are not SMAX units",
    "bane_vs_bane": "banelings are not SMAX units",
}
"""SMAC maps SMAX cannot express, with the reason (module docstring)."""

MPE_SCENARIOS = {
    "MPE_simple_spread_v3": "JaxMARL MPE cooperative navigation: N agents cover N landmarks",
    "MPE_simple_tag_v3": "JaxMARL MPE predator-prey: adversaries chase good agents among obstacles",
    "MPE_simple_speaker_listener_v4": "JaxMARL MPE speaker-listener: a speaker guides a listener to a goal",
}


def map_units(map_name: str) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """The unit type of every ally and of every enemy of a registered SMAC map."""
    if map_name in UNEXPRESSIBLE_MAPS:
        raise MarlaxError(f"SMAX cannot express the SMAC map {map_name}: {UNEXPRESSIBLE_MAPS[map_name]}")
    if map_name not in SMAX_MAPS:
        raise MarlaxError(
            f"unknown SMAX map {map_name!r}{suggest(map_name, SMAX_MAPS)}; allowed: {', '.join(SMAX_MAPS)}"
        )

    def expand(side: tuple[tuple[int, int], ...]) -> tuple[int, ...]:
        return tuple(t for t, count in side for _ in range(count))

    allies, enemies = SMAX_MAPS[map_name]
    return expand(allies), expand(enemies)


def register_worlds() -> None:
    """Register ``jaxmarl/SMAX-<map>`` for every map of :data:`SMAX_MAPS` and ``jaxmarl/<scenario>``
    for every :data:`MPE_SCENARIOS` entry (lazy entries: nothing of JaxMARL is imported)."""
    for map_name in SMAX_MAPS:
        allies, enemies = map_units(map_name)
        register(
            f"jaxmarl/SMAX-{map_name}",
            "marlax.interop.jaxmarl:SMAXWorld",
            f"JaxMARL SMAX {map_name}: {len(allies)} allies vs {len(enemies)} heuristic enemies "
            "(needs the jaxmarl extra)",
            map_name=map_name,
        )
    for scenario, text in MPE_SCENARIOS.items():
        register(
            f"jaxmarl/{scenario}",
            "marlax.interop.jaxmarl:MPEWorld",
            f"{text} (needs the jaxmarl extra)",
            scenario=scenario,
        )


def import_jaxmarl() -> Any:
    """The ``jaxmarl`` package, imported quietly; a one-line ``MarlaxError`` naming the extra without it."""
    if sys.modules.get("jaxmarl") is not None:
        return sys.modules["jaxmarl"]
    # jaxmarl prints on import, after its optional-brax probe has reset sys.stdout and sys.stderr
    # to sys.__stdout__ and sys.__stderr__: silence the print and put the streams back afterwards.
    saved = sys.stdout, sys.stderr, sys.__stdout__
    sys.stdout = sys.__stdout__ = io.StringIO()
    try:
        import jaxmarl
    except ImportError as err:
        raise MarlaxError(f"JaxMARL worlds need the jaxmarl extra: {EXTRA} ({err})") from None
    finally:
        sys.stdout, sys.stderr, sys.__stdout__ = saved
    return jaxmarl


def make(name: str, **options: Any) -> JaxMARLWorld:
    """A JaxMARL world as a marlax world: ``"SMAX-<map>"`` (:data:`SMAX_MAPS`), an MPE scenario
    (``"MPE_simple_spread_v3"``, ...) or any name of JaxMARL's registry, with or without the
    ``"jaxmarl/"`` prefix; ``options`` go to the world's constructor."""
    name = name.removeprefix("jaxmarl/")
    if name.startswith("SMAX-"):
        return _build(SMAXWorld, name, {"map_name": name[len("SMAX-") :]}, options)
    if name.startswith("MPE_"):
        return _build(MPEWorld, name, {"scenario": name}, options)
    jaxmarl = import_jaxmarl()
    known = list(jaxmarl.registered_envs) + [f"SMAX-{m}" for m in SMAX_MAPS]
    if name not in jaxmarl.registered_envs:
        raise MarlaxError(f"unknown JaxMARL environment {name!r}{suggest(name, known)}")
    try:
        env = jaxmarl.make(name, **options)
    except (TypeError, ValueError, AssertionError) as err:
        raise MarlaxError(f"jaxmarl/{name}: {err}") from None
    return adapt(env, f"jaxmarl/{name}")


def adapt(env: Any, name: str | None = None) -> JaxMARLWorld:
    """A built JaxMARL environment (no auto-reset wrapper around it) as a marlax world."""
    import_jaxmarl()
    return JaxMARLWorld(env, name or f"jaxmarl/{type(env).__name__}")


def _build(cls: type, name: str, fixed: dict[str, Any], options: dict[str, Any]) -> JaxMARLWorld:
    params = inspect.signature(cls.__init__).parameters
    allowed = [k for k in params if k != "self" and k not in fixed]
    hints = typing.get_type_hints(cls.__init__)
    for key in options:
        if key not in allowed:
            hint = suggest(key, allowed)
            raise MarlaxError(
                f"unknown option {key!r} for jaxmarl/{name}{hint}; allowed: {', '.join(allowed)}"
            )
    coerced = {k: coerce(v, hints.get(k, Any), f"jaxmarl/{name} option {k}") for k, v in options.items()}
    return cls(**fixed, **coerced)


@struct.dataclass
class JaxMARLState(EnvState):
    """State of an adapted world: ``step`` ``[]`` int32 and JaxMARL's own state ``world``."""

    world: Any


def _space(space: Any, what: str) -> Space:
    """A marlax space from a JaxMARL ``Discrete`` or ``Box``."""
    kind = type(space).__name__
    if kind == "Discrete":
        return Discrete(int(space.n))
    if kind == "Box":
        shape = tuple(int(s) for s in space.shape)
        if len(shape) != 1:
            raise MarlaxError(f"{what}: only flat Box action spaces are supported, got shape {shape}")
        return Box(float(np.min(np.asarray(space.low))), float(np.max(np.asarray(space.high))), shape)
    raise MarlaxError(f"{what}: unsupported JaxMARL action space {kind} (Discrete and Box are)")


def _strong(tree: Any) -> Any:
    """``tree`` with no weakly typed leaves. JaxMARL's resets and steps give some leaves different
    weak types (SMAX's enemy target index, MPE's ``done``): without this a program compiled for a
    reset state would compile again for a stepped one."""
    return jax.tree_util.tree_map(lambda x: jax.lax.convert_element_type(x, jnp.asarray(x).dtype), tree)


# Observation shapes of JaxMARL resets by the key of the options that decide them: tracing a reset
# took 0.7 s for SMAX 3m, and planning the bundled studies builds SMAX worlds 48 times (34 s of it).
_RESET_SHAPES: dict[Any, Any] = {}


class JaxMARLWorld(MultiAgentEnv):
    """A JaxMARL environment behind the marlax contract (module docstring)."""

    def __init__(self, env: Any, name: str = "jaxmarl"):
        self._setup(env, name)

    def _setup(
        self,
        env: Any,
        name: str,
        agent_types: tuple[int, ...] | None = None,
        shared_reward: bool = False,
        terminates: bool = True,
        state_dim: int | None = None,
        shapes_key: Any = None,
    ) -> None:
        """``shapes_key``: hashable options that decide the reset's observation shapes (None: trace
        the reset every time), so worlds built alike trace it once per process."""
        from jaxmarl.environments.multi_agent_env import MultiAgentEnv as JaxMARLBase

        self.jaxmarl_env = env
        self.agent_names: tuple[str, ...] = tuple(env.agents)
        n = len(self.agent_names)
        if n == 0:
            raise MarlaxError(f"{name}: the JaxMARL environment has no agents")
        # The true sizes, from a trace of reset: JaxMARL's declared spaces can disagree with its
        # observations (simple_tag's are computed for its default agent counts).
        obs_shapes = None if shapes_key is None else _RESET_SHAPES.get(shapes_key)
        if obs_shapes is None:
            obs_shapes, _ = jax.eval_shape(env.reset, jax.random.PRNGKey(0))
            if shapes_key is not None:
                _RESET_SHAPES[shapes_key] = obs_shapes
        missing = [a for a in self.agent_names if a not in obs_shapes]
        if missing:
            raise MarlaxError(f"{name}: reset gives no observation for {', '.join(missing)}")
        obs_sizes = tuple(int(np.prod(obs_shapes[a].shape)) for a in self.agent_names)
        spaces = tuple(_space(env.action_space(a), name) for a in self.agent_names)
        if len({isinstance(s, Discrete) for s in spaces}) > 1:
            raise MarlaxError(f"{name}: agents mix discrete and continuous action spaces")
        self.max_steps = int(getattr(env, "max_steps", 0) or 0)
        # Availability masks are discrete; a continuous SMAX still reports them and is not masked.
        discrete = isinstance(spaces[0], Discrete)
        self._has_avail = discrete and type(env).get_avail_actions is not JaxMARLBase.get_avail_actions
        self.masks_actions = self._has_avail  # read by marlax.interop.pettingzoo
        if agent_types is None:
            agent_types = self._types_from_classes(env, obs_sizes, spaces)
        self.spec = EnvSpec(
            name=name,
            num_agents=n,
            obs_sizes=obs_sizes,
            action_spaces=spaces,
            agent_types=tuple(int(t) for t in agent_types),
            episode_limit=self.max_steps + 1 if self.max_steps else 0,
            shared_reward=shared_reward,
            state_dim=int(state_dim if state_dim is not None else sum(obs_sizes)),
            terminates=terminates,
        )

    def _types_from_classes(self, env: Any, obs_sizes: tuple[int, ...], spaces: tuple[Space, ...]):
        try:
            classes = env.agent_classes() if callable(env.agent_classes) else env.agent_classes
        except (AttributeError, NotImplementedError, TypeError):
            classes = {}
        label = {a: c for c, members in dict(classes).items() for a in members}
        order: dict[Any, int] = {}
        keys = [(label.get(a), obs_sizes[i], spaces[i]) for i, a in enumerate(self.agent_names)]
        return tuple(order.setdefault(k, len(order)) for k in keys)

    def _stack_obs(self, obs: dict[str, jax.Array]) -> jax.Array:
        d = self.spec.obs_dim
        rows = []
        for a, size in zip(self.agent_names, self.spec.obs_sizes, strict=True):
            row = jnp.asarray(obs[a], jnp.float32).reshape(-1)
            if row.shape[0] != size:
                raise MarlaxError(
                    f"{self.spec.name}: {a}'s observation has {row.shape[0]} values, not {size}"
                )
            rows.append(row if size == d else jnp.pad(row, (0, d - size)))
        return jnp.stack(rows)

    def _action_dict(self, actions: jax.Array) -> dict[str, jax.Array]:
        if self.spec.discrete:
            actions = jnp.asarray(actions, jnp.int32)
            return {a: actions[i] for i, a in enumerate(self.agent_names)}
        actions = jnp.asarray(actions, jnp.float32)
        sizes = self.spec.action_sizes
        return {a: actions[i, : sizes[i]] for i, a in enumerate(self.agent_names)}

    def _stack_agents(self, values: dict[str, jax.Array], dtype: Any) -> jax.Array:
        return jnp.stack([jnp.asarray(values[a], dtype).reshape(()) for a in self.agent_names])

    def reset(self, key: jax.Array) -> tuple[jax.Array, JaxMARLState]:
        obs, world = self.jaxmarl_env.reset(key)
        return self._stack_obs(obs), JaxMARLState(step=jnp.zeros((), jnp.int32), world=_strong(world))

    def step(self, key: jax.Array, state: JaxMARLState, actions: jax.Array):
        obs, world, reward, dones, info = self.jaxmarl_env.step_env(
            key, state.world, self._action_dict(actions)
        )
        step = state.step + 1
        terminated, truncated = self._ends(world, jnp.asarray(dones["__all__"], jnp.bool_), step)
        new = JaxMARLState(step=step, world=_strong(world))
        return (
            self._stack_obs(obs),
            new,
            self._stack_agents(reward, jnp.float32),
            terminated,
            truncated,
            self._info(world, info),
        )

    def _ends(self, world: Any, done: jax.Array, step: jax.Array) -> tuple[jax.Array, jax.Array]:
        """``(terminated, truncated)`` of a step whose JaxMARL ``done`` is ``done``."""
        if not self.max_steps:
            return done, jnp.zeros((), jnp.bool_)
        limit = step >= self.max_steps
        return done & ~limit, done & limit

    def _info(self, world: Any, info: Any) -> dict[str, jax.Array]:
        if not isinstance(info, dict):
            return {}
        return {k: v for k, v in info.items() if isinstance(v, jax.Array)}

    def observe(self, state: JaxMARLState) -> jax.Array:
        return self._stack_obs(self.jaxmarl_env.get_obs(state.world))

    def action_mask(self, state: JaxMARLState) -> jax.Array:
        if not self._has_avail:
            return super().action_mask(state)
        avail = self.jaxmarl_env.get_avail_actions(state.world)
        a = self.spec.action_dim
        rows = []
        for name in self.agent_names:
            row = jnp.asarray(avail[name]).astype(jnp.bool_).reshape(-1)
            rows.append(row if row.shape[0] == a else jnp.pad(row, (0, a - row.shape[0])))
        return jnp.stack(rows)

    def global_state(self, state: JaxMARLState) -> jax.Array:
        obs = self.observe(state)
        return jnp.concatenate([obs[i, :size] for i, size in enumerate(self.spec.obs_sizes)])


class SMAXWorld(JaxMARLWorld):
    """A SMAC map in JaxMARL's SMAX, allies learning against the heuristic enemy (module docstring).

    Observation ``[N, D]``: SMAX's ``unit_list`` features (or ``conic``), reward shared,
    ``global_state`` SMAX's world state ``[12 U]`` for ``U`` units of both sides.
    Actions ``[N]`` int32: 0 north, 1 east, 2 south, 3 west, 4 stop, ``5 + j`` attack enemy
    ``j``; ``continuous_actions`` uses SMAX's 4-value continuous action in ``[0, 1]`` instead.
    Evaluation reports ``win_rate``, the share of episodes with a won step (``battle_won``).
    """

    # Per-episode indicators evaluation derives from per-step info (marlax.experiment.evaluate).
    episode_rates = {"win_rate": ("battle_won", "any")}
    metric_kinds = {"battle_won": "rate"}  # an event (envs.core.METRIC_KINDS)

    def __init__(
        self,
        map_name: str = "3m",
        max_steps: int = 100,
        enemy_shoots: bool = True,
        attack_mode: Literal["closest", "random"] = "closest",
        see_enemy_actions: bool = True,
        walls_cause_death: bool = True,
        won_battle_bonus: float = 1.0,
        observation_type: Literal["unit_list", "conic"] = "unit_list",
        continuous_actions: bool = False,
    ):
        """Build the world (SMAX's own options, passed to ``HeuristicEnemySMAX``).

        Args:
            map_name: the SMAC map, a key of SMAX_MAPS (each ``jaxmarl/SMAX-<map>`` id sets it).
            max_steps: SMAX's time limit, at least 1; an episode lasts at most max_steps + 1 steps.
            enemy_shoots: the heuristic enemies attack; false: they only move.
            attack_mode: how a heuristic enemy picks its target among those in range: closest or random.
            see_enemy_actions: observations show enemy units' last move and attack; false: zeros.
            walls_cause_death: a unit that touches the edge of the map dies.
            won_battle_bonus: added to the team reward on the step the allies win.
            observation_type: unit_list (a slot per other unit) or conic (32 sectors of 2 slots in sight).
            continuous_actions: SMAX's 4-value continuous action in [0, 1] instead of moves and attacks.
        """
        allies, enemies = map_units(map_name)
        if max_steps < 1:
            raise MarlaxError(f"SMAX max_steps must be at least 1, got {max_steps}")
        import_jaxmarl()
        from jaxmarl.environments.smax import HeuristicEnemySMAX, Scenario

        scenario = Scenario(
            unit_types=jnp.asarray(allies + enemies, jnp.uint8),
            num_allies=len(allies),
            num_enemies=len(enemies),
            smacv2_position_generation=False,
            smacv2_unit_type_generation=False,
        )
        env = HeuristicEnemySMAX(
            enemy_shoots=enemy_shoots,
            attack_mode=attack_mode,
            scenario=scenario,
            max_steps=int(max_steps),
            see_enemy_actions=see_enemy_actions,
            walls_cause_death=walls_cause_death,
            won_battle_bonus=float(won_battle_bonus),
            observation_type=observation_type,
            action_type="continuous" if continuous_actions else "discrete",
        )
        self.map_name = map_name
        self.num_allies, self.num_enemies = len(allies), len(enemies)
        self.unit_types = np.asarray(allies + enemies, np.int32)
        self._setup(
            env,
            f"jaxmarl/SMAX-{map_name}",
            agent_types=allies,
            shared_reward=True,
            terminates=True,
            state_dim=int(env.state_size),
            shapes_key=("smax", map_name, observation_type, see_enemy_actions, continuous_actions),
        )

    def _sides(self, world: Any) -> tuple[jax.Array, jax.Array]:
        """``(allies wiped out, enemies wiped out)`` of a (heuristic-enemy) SMAX state."""
        alive = world.state.unit_alive
        return ~jnp.any(alive[: self.num_allies]), ~jnp.any(alive[self.num_allies :])

    def _ends(self, world, done, step):
        allies_out, enemies_out = self._sides(world)
        battle_over = allies_out | enemies_out
        return battle_over, done & ~battle_over

    def _info(self, world, info):
        allies_out, enemies_out = self._sides(world)
        return {"battle_won": (enemies_out & ~allies_out).astype(jnp.float32)}

    def global_state(self, state: JaxMARLState) -> jax.Array:
        return jnp.asarray(self.jaxmarl_env.get_world_state(state.world), jnp.float32)

    def entities(self, state: JaxMARLState) -> Entities:
        env, units = self.jaxmarl_env, state.world.state
        types = jnp.asarray(units.unit_types, jnp.int32)
        team = (jnp.arange(types.shape[0]) >= self.num_allies).astype(jnp.int32)
        health = units.unit_health / jnp.asarray(env.unit_type_health)[types]
        cooldown = jnp.clip(
            units.unit_weapon_cooldowns / jnp.asarray(env.unit_type_weapon_cooldowns)[types], 0, 1
        )
        alive = units.unit_alive
        feat = jnp.stack([health, cooldown, alive.astype(jnp.float32), team.astype(jnp.float32)], axis=-1)
        present = alive | (team == 0)
        return Entities.build(
            units.unit_positions, types + len(UNIT_TYPES) * team, feat=feat, present=present
        )

    def render(self, state: JaxMARLState, ax: Any) -> None:
        from matplotlib.patches import Circle

        env, units = self.jaxmarl_env, jax.device_get(state.world.state)
        radius = np.asarray(env.unit_type_radiuses)
        ax.clear()
        for u in np.flatnonzero(np.asarray(units.unit_alive)):
            ally = u < self.num_allies
            t = int(units.unit_types[u])
            x, y = (float(v) for v in units.unit_positions[u])
            fraction = float(units.unit_health[u]) / float(np.asarray(env.unit_type_health)[t])
            colour = (0.25, 0.4, 0.85) if ally else (0.85, 0.3, 0.3)
            ax.add_patch(
                Circle(
                    (x, y), float(radius[t]), facecolor=colour, edgecolor="black", alpha=0.4 + 0.6 * fraction
                )
            )
            ax.text(x, y, env.unit_type_shorthands[t], ha="center", va="center", fontsize=6, color="white")
        ax.set_xlim(0, env.map_width)
        ax.set_ylim(0, env.map_height)
        ax.set_aspect("equal")
        ax.set_title(f"{self.map_name}, step {int(state.step)}")


class MPEWorld(JaxMARLWorld):
    """A JaxMARL MPE scenario (module docstring); unset options keep JaxMARL's defaults."""

    def __init__(
        self,
        scenario: str = "MPE_simple_spread_v3",
        max_steps: int = 25,
        continuous_actions: bool = False,
        num_agents: int | None = None,
        num_landmarks: int | None = None,
        local_ratio: float | None = None,
        num_good_agents: int | None = None,
        num_adversaries: int | None = None,
        num_obs: int | None = None,
    ):
        """Build the world; a count option the scenario does not take raises.

        Args:
            scenario: the JaxMARL MPE scenario (``MPE_...``; each ``jaxmarl/MPE_...`` id sets it).
            max_steps: JaxMARL's time limit, at least 1; an episode lasts max_steps + 1 steps.
            continuous_actions: JaxMARL's continuous actions instead of its discrete ones.
            num_agents: agents (simple_spread; speaker_listener takes only 2); None: JaxMARL's default.
            num_landmarks: landmarks (simple_spread; speaker_listener takes only 3); None: JaxMARL's default.
            local_ratio: simple_spread's weight in [0, 1] of the agent's own collision reward; None: 0.5.
            num_good_agents: simple_tag's good agents; None: JaxMARL's default (1).
            num_adversaries: simple_tag's adversaries; None: JaxMARL's default (3).
            num_obs: simple_tag's obstacles; None: JaxMARL's default (2).
        """
        jaxmarl = import_jaxmarl()
        if not scenario.startswith("MPE_") or scenario not in jaxmarl.registered_envs:
            known = [e for e in jaxmarl.registered_envs if e.startswith("MPE_")]
            raise MarlaxError(f"unknown JaxMARL MPE scenario {scenario!r}{suggest(scenario, known)}")
        if max_steps < 1:
            raise MarlaxError(f"{scenario}: max_steps must be at least 1, got {max_steps}")
        options = {
            "num_agents": num_agents,
            "num_landmarks": num_landmarks,
            "local_ratio": local_ratio,
            "num_good_agents": num_good_agents,
            "num_adversaries": num_adversaries,
            "num_obs": num_obs,
        }
        options = {k: v for k, v in options.items() if v is not None}
        try:
            env = jaxmarl.make(
                scenario,
                max_steps=int(max_steps),
                action_type="Continuous" if continuous_actions else "Discrete",
                **options,
            )
        except (TypeError, ValueError, AssertionError) as err:
            raise MarlaxError(f"{scenario}: {err}") from None
        # JaxMARL passes options a scenario does not name on to its base class, which ignores them.
        accepted = inspect.signature(type(env).__init__).parameters
        unknown = [k for k in options if k not in accepted]
        if unknown:
            allowed = [
                k
                for k in accepted
                if k
                in (
                    "num_agents",
                    "num_landmarks",
                    "local_ratio",
                    "num_good_agents",
                    "num_adversaries",
                    "num_obs",
                )
            ]
            raise MarlaxError(
                f"{scenario} has no option {unknown[0]!r}; its options: max_steps, continuous_actions"
                + "".join(f", {k}" for k in allowed)
            )
        self.scenario = scenario
        self._setup(env, f"jaxmarl/{scenario}", shared_reward=False, terminates=False)

    def _ends(self, world, done, step):
        return jnp.zeros((), jnp.bool_), done

    def entities(self, state: JaxMARLState) -> Entities:
        env, world = self.jaxmarl_env, state.world
        kind = np.asarray([0] * env.num_agents + [1] * env.num_landmarks, np.int32)
        radius = jnp.asarray(env.rad, jnp.float32)[:, None]
        return Entities.build(world.p_pos, kind, vel=world.p_vel, feat=radius)

    def render(self, state: JaxMARLState, ax: Any) -> None:
        from marlax.envs.particle.render import draw_particles

        env = self.jaxmarl_env
        colours = [tuple(c / 255.0 for c in colour) for colour in env.colour]
        draw_particles(
            ax, np.asarray(state.world.p_pos), np.asarray(env.rad), colours, title=f"step {int(state.step)}"
        )
