"""A trained policy played inside the reference package's own environment, beside marlax's world.

:func:`compare` (what ``marlax eval RUN --in-reference`` prints) plays the same number of
episodes per seed in marlax's world (:func:`marlax.experiment.runner.evaluate_policy`) and in
the reference package's environment built with the run's options, and reports both returns
(summed over agents, as every marlax evaluation reports them). :func:`play` is the reference
side alone. The references (:data:`REFERENCES`):

* ``simple_spread-v3``/``-v4``: mpe2 1.2.0's ``simple_spread_v4.parallel_env``;
* ``simple_tag-v3``/``-v4``: mpe2 1.2.0's ``simple_tag_v4.parallel_env``;
* ``lbf-v0``: lbforaging 2.0.0's ``ForagingEnv``;
* ``rware-v0``: rware 2.0.0's ``Warehouse`` with flattened observations;
* ``jaxmarl/...`` (SMAX maps, MPE): JaxMARL's own ``reset`` and ``step`` (its auto-reset
  included) on its per-agent dictionaries, ``vmap``-ped over the episodes;
* ``football-v0``: the real Google Research Football, one engine per episode in worker processes
  (:mod:`marlax.interop.gfootball`; install it with ``scripts/install_gfootball.sh``).

The policy acts on the reference's observations (each agent's vector padded with zeros to the
width it was trained with) and, where the reference has them, its valid actions as the mask
(lbforaging's valid actions, SMAX's available actions); elsewhere only the padding of
heterogeneous action spaces is masked, as in marlax's worlds. The episodes of one seed run in
lockstep, so the policy is called once per step for all of them; each is counted until the
reference says it ended. Modes are :func:`marlax.experiment.evaluate.episodes`'s: ``sample``,
``greedy`` and ``random`` (uniform valid actions).

The converters of :mod:`marlax.interop.reference` tie the two sides together: after each seed's
first reset the reference's live state is converted to marlax's, and marlax's world must
observe what the reference returned (to :data:`OBS_ATOL`), else the two were built with
different options and a one-line :class:`~marlax.errors.MarlaxError` says so. Networks that
read the world's entities get them from the converted states at every step.

What cannot be compared: worlds without a reference package (the coverage world, blind
particle spread, the base/goal worlds, the coloured warehouse) and options only marlax has (the
observation and shaping wrappers every world accepts, LBF's ``fixed_levels``, its
``grid_observation`` and a time limit of 0, simple_tag's ``force_actions`` and individual
``capture_reward``): each is a one-line error. Differences that stay inside the noise:
simple_spread-v3's last-cycle rule under ``terminate_on_success`` becomes v4's (mpe2 1.2.0
ships only v4); LBF's chained collisions (marlax blocks them unless ``reference_collisions``:
about 1% of random steps with 4 agents, none with 2); and each side draws its episodes from its
own generator, so the episodes are different draws from the same distributions.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import jax
import jax.numpy as jnp
import numpy as np

from marlax.envs.core import MultiAgentEnv, env_options
from marlax.errors import MarlaxError

MODES = ("sample", "greedy", "random")

SEED_STRIDE = 100_000
"""Reference episode ``e`` of seed slot ``s`` resets with seed ``train.seed + SEED_STRIDE * s + e``."""

OBS_ATOL = 1e-4
"""Largest difference allowed between the reference's first observation and marlax's observation
of the converted state (float32 rounding of mpe2's float64 positions is about 1e-7)."""

REFERENCES = {
    "simple_spread-v3": "mpe2 simple_spread_v4",
    "simple_spread-v4": "mpe2 simple_spread_v4",
    "simple_tag-v3": "mpe2 simple_tag_v4",
    "simple_tag-v4": "mpe2 simple_tag_v4",
    "lbf-v0": "lbforaging ForagingEnv",
    "rware-v0": "rware Warehouse",
    "football-v0": "gfootball 2.10.2 (the real GRF)",
}
"""marlax ids with a reference package and the environment each is played in; the ``jaxmarl/...``
ids are played in JaxMARL's own environment."""


def reference_name(env_id: str) -> str:
    """The reference environment of ``env_id``; a one-line error naming the worlds that have one."""
    if env_id in REFERENCES:
        return REFERENCES[env_id]
    if env_id.startswith("jaxmarl/"):
        return f"JaxMARL {env_id.removeprefix('jaxmarl/')}"
    raise MarlaxError(
        f"{env_id} has no reference implementation to be evaluated in; worlds that have one: "
        f"{', '.join(REFERENCES)} and every jaxmarl/... world"
    )


@dataclasses.dataclass
class Steps:
    """What ``B`` reference environments return: observations ``[B, N, D]`` float32 padded to the
    policy's width, action masks ``[B, N, A]`` bool, rewards ``[B, N]`` float32 and whether each
    episode ended ``[B]`` bool (both zero after a reset)."""

    obs: np.ndarray
    mask: np.ndarray
    reward: np.ndarray
    done: np.ndarray


class Batch(Protocol):
    """``B`` reference environments stepped together (:class:`HostBatch`, :class:`JaxMARLBatch`)."""

    def reset(self, seeds: Sequence[int]) -> Steps: ...

    def step(self, actions: np.ndarray, alive: np.ndarray) -> Steps: ...

    def marlax_state(self, index: int) -> Any: ...

    def entities(self) -> Any: ...


def _padding_mask(env: MultiAgentEnv) -> np.ndarray:
    """``[N, A]``: each agent's real actions (the mask of a world without availability rules)."""
    sizes = np.asarray(env.spec.action_sizes)
    return np.arange(env.spec.action_dim)[None, :] < sizes[:, None]


def _rows(obs: Sequence[Any], width: int) -> np.ndarray:
    """``[N, width]`` float32 from per-agent vectors of their true sizes."""
    out = np.zeros((len(obs), width), np.float32)
    for i, row in enumerate(obs):
        flat = np.asarray(row, np.float32).reshape(-1)
        if flat.shape[0] > width:
            raise MarlaxError(
                f"the reference observes {flat.shape[0]} values for agent {i}, more than marlax's world "
                f"({width}): the two worlds were built with different options"
            )
        out[i, : flat.shape[0]] = flat
    return out


def _stacked_entities(world: MultiAgentEnv, states: Sequence[Any]) -> Any:
    """``world``'s entities of each converted state, stacked on a leading episode axis ``[B, ...]``."""
    return jax.tree_util.tree_map(lambda *x: jnp.stack(x), *[world.entities(s) for s in states])


class HostBatch:
    """``B`` environments of a Python reference package, stepped one after another on the host.

    ``make()`` builds one; ``reset_one(env, seed) -> (obs rows, mask [N, A_ref] | None)``,
    ``step_one(env, actions [N] or [N, A]) -> (obs rows, rewards [N], done, mask | None)`` and
    ``convert(env) -> (marlax_env, state)`` (a converter of :mod:`marlax.interop.reference`)
    speak to it.
    """

    def __init__(
        self,
        world: MultiAgentEnv,
        size: int,
        make: Callable[[], Any],
        reset_one: Callable[[Any, int], tuple[Sequence[Any], np.ndarray | None]],
        step_one: Callable[[Any, np.ndarray], tuple[Sequence[Any], Sequence[float], bool, np.ndarray | None]],
        convert: Callable[[Any], tuple[MultiAgentEnv, Any]],
    ):
        self.world = world
        self.envs = [make() for _ in range(size)]
        self._reset_one, self._step_one, self._convert = reset_one, step_one, convert
        self._padding = _padding_mask(world)
        self._obs = np.zeros((size, world.spec.num_agents, world.spec.obs_dim), np.float32)
        self._mask = np.broadcast_to(self._padding, (size, *self._padding.shape)).copy()

    def _store(self, b: int, obs: Sequence[Any], mask: np.ndarray | None) -> None:
        self._obs[b] = _rows(obs, self.world.spec.obs_dim)
        if mask is not None:
            self._mask[b] = False
            self._mask[b, :, : mask.shape[1]] = mask

    def reset(self, seeds: Sequence[int]) -> Steps:
        for b, (env, seed) in enumerate(zip(self.envs, seeds, strict=True)):
            self._store(b, *self._reset_one(env, int(seed)))
        n = self.world.spec.num_agents
        return Steps(
            self._obs.copy(),
            self._mask.copy(),
            np.zeros((len(seeds), n), np.float32),
            np.zeros(len(seeds), bool),
        )

    def step(self, actions: np.ndarray, alive: np.ndarray) -> Steps:
        size, n = self._obs.shape[:2]
        reward, done = np.zeros((size, n), np.float32), np.zeros(size, bool)
        for b in np.flatnonzero(alive):  # an ended episode is no longer stepped nor counted
            obs, r, d, mask = self._step_one(self.envs[b], actions[b])
            self._store(b, obs, mask)
            reward[b], done[b] = np.asarray(r, np.float32), bool(d)
        return Steps(self._obs.copy(), self._mask.copy(), reward, done)

    def marlax_state(self, index: int) -> Any:
        return self._convert(self.envs[index])[1]

    def entities(self) -> Any:
        return _stacked_entities(self.world, [self.marlax_state(b) for b in range(len(self.envs))])


class JaxMARLBatch:
    """``B`` episodes of a JaxMARL environment: its own ``reset`` and ``step`` (JaxMARL's auto-reset
    included), ``vmap``-ped and ``jit``-ted, on the per-agent dictionaries JaxMARL speaks."""

    def __init__(self, world: Any, size: int, seed: int):
        from marlax.interop.jaxmarl import JaxMARLState

        env, spec = world.jaxmarl_env, world.spec
        names = tuple(env.agents)
        padding = jnp.asarray(_padding_mask(world))
        masks = bool(getattr(world, "masks_actions", False))
        self.world, self.size, self.names = world, size, names
        self._key = jax.random.PRNGKey(seed)
        self._state: Any = None
        self._steps = np.zeros(size, np.int32)
        self._state_type = JaxMARLState

        def avail(state):
            if not masks:
                return padding
            a = env.get_avail_actions(state)
            rows = [jnp.asarray(a[k]).astype(bool).reshape(-1) for k in names]
            return jnp.stack([jnp.pad(r, (0, spec.action_dim - r.shape[0])) for r in rows])

        def reset(key):
            obs, state = env.reset(key)
            return obs, state, avail(state)

        def step(key, state, actions):
            if spec.discrete:
                acts = {k: actions[i].astype(jnp.int32) for i, k in enumerate(names)}
            else:
                acts = {k: actions[i, : spec.action_sizes[i]] for i, k in enumerate(names)}
            obs, state, reward, dones, _ = env.step(key, state, acts)
            rewards = jnp.stack([jnp.asarray(reward[k], jnp.float32) for k in names])
            return obs, state, rewards, dones["__all__"], avail(state)

        self._reset = jax.jit(jax.vmap(reset))
        self._step = jax.jit(jax.vmap(step))
        self._entities = jax.jit(jax.vmap(lambda t, s: world.entities(JaxMARLState(step=t, world=s))))

    def _obs(self, obs: dict[str, Any]) -> np.ndarray:
        out = np.zeros((self.size, len(self.names), self.world.spec.obs_dim), np.float32)
        for i, k in enumerate(self.names):
            rows = np.asarray(obs[k], np.float32).reshape(self.size, -1)
            out[:, i, : rows.shape[1]] = rows
        return out

    def reset(self, seeds: Sequence[int]) -> Steps:
        keys = jax.vmap(jax.random.PRNGKey)(jnp.asarray(np.asarray(seeds, np.uint32)))
        obs, self._state, mask = self._reset(keys)
        self._steps[:] = 0
        n = len(self.names)
        return Steps(
            self._obs(obs), np.asarray(mask), np.zeros((self.size, n), np.float32), np.zeros(self.size, bool)
        )

    def step(self, actions: np.ndarray, alive: np.ndarray) -> Steps:
        self._key, sub = jax.random.split(self._key)
        obs, self._state, reward, done, mask = self._step(
            jax.random.split(sub, self.size), self._state, actions
        )
        self._steps += 1
        return Steps(self._obs(obs), np.asarray(mask), np.asarray(reward), np.asarray(done))

    def marlax_state(self, index: int) -> Any:
        world = jax.tree_util.tree_map(lambda x: x[index], self._state)
        return self._state_type(step=jnp.asarray(self._steps[index]), world=world)

    def entities(self) -> Any:
        return self._entities(jnp.asarray(self._steps), self._state)


def _options(env_id: str, given: dict[str, Any]) -> dict[str, Any]:
    """The world's constructor options: its id's defaults replaced by the run's ``given`` ones.

    The options of the wrappers every world accepts (observation frames, shaping) have no
    counterpart in a reference package and raise.
    """
    params = env_options(env_id)
    extra = sorted(set(given) - set(params))
    if extra:
        raise MarlaxError(
            f"--in-reference plays the reference's own observations and rewards; the option "
            f"{extra[0]!r} of {env_id} has no counterpart in {reference_name(env_id)}"
        )
    return {**{k: p.default for k, p in params.items()}, **given}


def _translate(
    env_id: str, options: dict[str, Any], accepted: Sequence[str], rename: dict[str, str] | None = None
) -> dict[str, Any]:
    """The reference's keyword arguments: options it ``accepted`` (some under another name), the
    rest dropped where they keep marlax's default, else a one-line error."""
    rename = rename or {}
    defaults = {k: p.default for k, p in env_options(env_id).items()}
    out = {}
    for key, value in options.items():
        target = rename.get(key, key)
        if target in accepted:
            out[target] = value
        elif value != defaults.get(key):
            raise MarlaxError(
                f"{env_id} option {key}={value!r} has no counterpart in {reference_name(env_id)}; "
                f"--in-reference needs its default {defaults.get(key)!r}"
            )
    return out


def _mpe2(env_id: str, world: MultiAgentEnv, options: dict[str, Any], size: int) -> HostBatch:
    from marlax.interop.reference import mpe2_state

    if env_id.startswith("simple_spread"):
        from mpe2 import simple_spread_v4 as module
        from mpe2.simple_spread.simple_spread import raw_env

        rename = {"num_agents": "N"}
    else:
        from mpe2 import simple_tag_v4 as module
        from mpe2.simple_tag.simple_tag import raw_env

        rename = {}
    accepted = [k for k in inspect.signature(raw_env.__init__).parameters if k != "self"]
    kwargs = _translate(env_id, {k: v for k, v in options.items() if k != "version"}, accepted, rename)
    continuous = bool(kwargs.get("continuous_actions", False))

    def reset_one(env, seed):
        obs, _ = env.reset(seed=seed)
        return [obs[a] for a in env.possible_agents], None

    def step_one(env, actions):
        names = env.possible_agents
        acts = {
            a: (np.asarray(actions[i], np.float32) if continuous else int(actions[i]))
            for i, a in enumerate(names)
        }
        obs, reward, term, trunc, _ = env.step(acts)
        done = all(term.values()) or all(trunc.values())
        return [obs[a] for a in names], [reward[a] for a in names], done, None

    return HostBatch(
        world,
        size,
        lambda: module.parallel_env(**kwargs),
        reset_one,
        step_one,
        lambda env: mpe2_state(env, version=int(options["version"])),
    )


def _lbforaging(env_id: str, world: MultiAgentEnv, options: dict[str, Any], size: int) -> HostBatch:
    from lbforaging.foraging.environment import ForagingEnv

    from marlax.interop.lbf_reference import lbforaging_state

    if options["fixed_levels"]:
        raise MarlaxError(
            f"{env_id} option fixed_levels={tuple(options['fixed_levels'])} has no counterpart in "
            "lbforaging (it draws every level); --in-reference needs fixed_levels=()"
        )
    for key in ("grid_observation", "max_steps"):
        if bool(options[key]) != (key == "max_steps"):
            needs = "a time limit (max_steps > 0)" if key == "max_steps" else "grid_observation=false"
            raise MarlaxError(
                f"{env_id} option {key}={options[key]!r} has no counterpart in lbforaging 2.0.0; "
                f"--in-reference needs {needs}"
            )
    rows = int(options["size"])
    cols = int(options["cols"]) or rows
    kwargs = dict(
        players=int(options["num_agents"]),
        min_player_level=int(options["min_player_level"]),
        max_player_level=int(options["max_player_level"]),
        min_food_level=int(options["min_food_level"]),
        max_food_level=int(options["max_food_level"]) or None,  # marlax's 0 and lbforaging's None: automatic
        field_size=(rows, cols),
        max_num_food=int(options["num_food"]),
        sight=int(options["sight"]) or max(rows, cols),  # marlax's 0: the whole grid
        max_episode_steps=int(options["max_steps"]),
        force_coop=bool(options["force_coop"]),
        normalize_reward=bool(options["normalize_reward"]),
        grid_observation=False,
        observe_agent_levels=bool(options["observe_agent_levels"]),
        penalty=float(options["penalty"]),
    )

    def mask(env) -> np.ndarray:
        valid = env._valid_actions  # {player: [Action]}
        out = np.zeros((len(env.players), world.spec.action_dim), bool)
        for i, player in enumerate(env.players):
            out[i, [a.value for a in valid[player]]] = True
        return out

    def reset_one(env, seed):
        obs, _ = env.reset(seed=seed)
        return list(obs), mask(env)

    def step_one(env, actions):
        obs, reward, terminated, truncated, _ = env.step(tuple(int(a) for a in actions))
        return list(obs), reward, bool(terminated or truncated), mask(env)

    return HostBatch(world, size, lambda: ForagingEnv(**kwargs), reset_one, step_one, lbforaging_state)


def _rware(env_id: str, world: MultiAgentEnv, options: dict[str, Any], size: int) -> HostBatch:
    from rware.warehouse import ObservationType, RewardType, Warehouse

    from marlax.envs.grid.rware import LAYOUTS
    from marlax.interop.rware_reference import rware_state

    if int(options["num_colours"]) != 1:
        raise MarlaxError(
            f"{env_id} option num_colours={options['num_colours']} has no counterpart in rware "
            "(it has no colours); --in-reference needs num_colours=1"
        )
    rows, cols = LAYOUTS[options["layout"]]
    agents = int(options["num_agents"])
    kwargs = dict(
        shelf_columns=int(options["shelf_columns"]) or cols,
        column_height=int(options["column_height"]),
        shelf_rows=int(options["shelf_rows"]) or rows,
        n_agents=agents,
        msg_bits=0,
        sensor_range=int(options["sensor_range"]),
        request_queue_size=int(options["request_queue_size"]) or agents,
        max_inactivity_steps=int(options["max_inactivity_steps"]) or None,
        max_steps=int(options["max_steps"]) or None,
        reward_type=RewardType[str(options["reward_type"]).upper()],
        observation_type=ObservationType.FLATTENED,
    )

    def reset_one(env, seed):
        obs, _ = env.reset(seed=seed)
        return list(obs), None

    def step_one(env, actions):
        obs, reward, done, truncated, _ = env.step([int(a) for a in actions])
        return list(obs), reward, bool(done or truncated), None

    return HostBatch(world, size, lambda: Warehouse(**kwargs), reset_one, step_one, rware_state)


class GRFReference:
    """``B`` real GRF environments (:class:`marlax.interop.gfootball.GRFBatch`) as a :class:`Batch`:
    GRF's ``simple115v2`` observations, its rewards and episode ends; every action is valid.

    GRF moves its agents between players by its own rule, so the check compares every field of
    ``simple115v2`` but the active player (``compared``); the policy sees GRF's own.
    """

    compared = np.r_[0:97, 108:115]

    def __init__(self, world: MultiAgentEnv, options: dict[str, Any], size: int, seed: int):
        from marlax.interop.gfootball import GRFBatch

        self.world = world
        self.grf = GRFBatch(options["scenario"], options["controlled"], options["rewards"], size, seed)
        padding = _padding_mask(world)
        self._mask = np.broadcast_to(padding, (size, *padding.shape)).copy()

    def reset(self, seeds: Sequence[int]) -> Steps:
        obs = self.grf.reset(seeds)
        n = self.world.spec.num_agents
        return Steps(
            obs, self._mask.copy(), np.zeros((len(seeds), n), np.float32), np.zeros(len(seeds), bool)
        )

    def step(self, actions: np.ndarray, alive: np.ndarray) -> Steps:
        obs, reward, done = self.grf.step(np.asarray(actions), alive)
        return Steps(obs, self._mask.copy(), reward, done)

    def marlax_state(self, index: int) -> Any:
        from marlax.interop.gfootball import state_from_raw

        world = self.world
        return state_from_raw(self.grf.raw[index], world.teams, world.limit)  # type: ignore[attr-defined]

    def entities(self) -> Any:
        return _stacked_entities(self.world, [self.marlax_state(b) for b in range(self.grf.size)])

    def close(self) -> None:
        self.grf.close()


def _gfootball(env_id: str, world: MultiAgentEnv, options: dict[str, Any], size: int, seed: int) -> Batch:
    kwargs = _translate(env_id, options, ["scenario", "controlled", "rewards"])
    return GRFReference(world, {**options, **kwargs}, size, seed)


_BUILDERS = {
    "simple_spread-v3": _mpe2,
    "simple_spread-v4": _mpe2,
    "simple_tag-v3": _mpe2,
    "simple_tag-v4": _mpe2,
    "lbf-v0": _lbforaging,
    "rware-v0": _rware,
}


def batch(env_id: str, world: MultiAgentEnv, given: dict[str, Any], size: int, seed: int = 0) -> Batch:
    """``size`` reference environments equivalent to ``world`` (built from ``env_id`` with the
    options ``given``)."""
    reference_name(env_id)  # a world without a reference fails here, before anything is built
    if world is not getattr(world, "unwrapped", world):
        raise MarlaxError(
            f"--in-reference plays the reference's own observations and rewards; {env_id} is wrapped "
            "(observation or shaping options) and has no counterpart there"
        )
    if env_id.startswith("jaxmarl/"):
        return JaxMARLBatch(world, size, seed)
    if env_id == "football-v0":
        return _gfootball(env_id, world, _options(env_id, dict(given)), size, seed)
    return _BUILDERS[env_id](env_id, world, _options(env_id, dict(given)), size)


def check(
    env_id: str, world: MultiAgentEnv, refs: Batch, steps: Steps, observe: Callable | None = None
) -> None:
    """marlax's world must observe the converted state of the first reference environment as the
    reference observed it (``observe``: ``world.observe``, compiled once by the caller)."""
    ours = np.asarray((observe or jax.jit(world.observe))(refs.marlax_state(0)))
    columns = getattr(refs, "compared", slice(None))  # what both worlds define alike
    diff = float(np.abs(ours[..., columns] - steps.obs[0][..., columns]).max())
    if not diff <= OBS_ATOL:
        raise MarlaxError(
            f"{reference_name(env_id)} observes its first state differently from marlax's {env_id} "
            f"(largest difference {diff:.3g}): the two worlds were built with different options"
        )


def _actor(world: MultiAgentEnv, policy: Any, mode: str) -> Callable:
    """``(actor_params, keys [B], obs [B, N, D], mask [B, N, A], carry [B, N, H], first [B],
    entities [B, ...] | None) -> (actions [B, N] or [B, N, A], carry)``, compiled."""
    from marlax.envs.scripted import random_actions

    space = world.spec.action_spaces[0]

    def one(actor, key, obs, mask, carry, first, entities):
        if mode == "random":
            return random_actions(world, key, mask), carry
        action, carry = policy.act(actor, key, obs, mask, carry, first, mode == "greedy", entities)
        return (action if world.spec.discrete else jnp.clip(action, space.low, space.high)), carry

    return jax.jit(jax.vmap(one, in_axes=(None, 0, 0, 0, 0, 0, 0)))


def play(
    env_id: str,
    world: MultiAgentEnv,
    options: dict[str, Any],
    policy: Any,
    params: Any,
    episodes: int,
    mode: str,
    seed: int = 0,
) -> dict[str, np.ndarray]:
    """``policy`` with ``params`` (a leading seed axis ``[S, ...]``) for ``episodes`` episodes per
    seed in the reference environment of ``env_id``: ``{"return": [S, E], "length": [S, E]}``,
    returns summed over agents. ``world`` is marlax's (built with ``options``): it gives the
    padded sizes and, through the converters, the entities and the consistency check."""
    from marlax.experiment.evaluate import DEFAULT_HORIZON
    from marlax.experiment.runner import EVAL_SEED_OFFSET

    if mode not in MODES:
        raise MarlaxError(f"unknown evaluation mode {mode!r}; allowed: {', '.join(MODES)}")
    refs = batch(env_id, world, options, episodes, seed)
    act = _actor(world, policy, mode)
    observe = jax.jit(world.observe)
    horizon = world.spec.episode_limit or DEFAULT_HORIZON
    seeds = jax.tree_util.tree_leaves(params)[0].shape[0]
    returns, lengths = np.zeros((seeds, episodes)), np.zeros((seeds, episodes))
    try:
        for s in range(seeds):
            actor = jax.tree_util.tree_map(lambda p, s=s: p[s], params)["actor"]
            steps = refs.reset([seed + SEED_STRIDE * s + e for e in range(episodes)])
            check(env_id, world, refs, steps, observe)
            key = jax.random.PRNGKey(seed + s + EVAL_SEED_OFFSET)
            carry = policy.initial_carry((episodes,))
            alive = np.ones(episodes, bool)
            for t in range(horizon):
                if not alive.any():
                    break
                key, sub = jax.random.split(key)
                entities = refs.entities() if policy.needs_entities else None
                first = np.full(episodes, t == 0)
                action, carry = act(
                    actor, jax.random.split(sub, episodes), steps.obs, steps.mask, carry, first, entities
                )
                steps = refs.step(np.asarray(action), alive)
                returns[s] += steps.reward.sum(axis=1) * alive
                lengths[s] += alive
                alive &= ~steps.done
    finally:
        if hasattr(refs, "close"):
            refs.close()  # worker processes (the real GRF's) end with the evaluation
    return {"return": returns, "length": lengths}


def summarise(returns: np.ndarray) -> dict[str, Any]:
    """Per-seed means ``[S]`` of ``returns [S, E]``, their mean and std across seeds (what
    ``marlax eval`` prints) and the std over every episode."""
    per_seed = returns.mean(axis=1)
    return {
        "return_mean": float(per_seed.mean()),
        "return_std": float(per_seed.std()),
        "episode_std": float(returns.std()),
        "per_seed": [round(float(x), 4) for x in per_seed],
    }


def compare(loaded: Any, episodes: int, mode: str, ours: np.ndarray | None = None) -> dict[str, Any]:
    """A trained policy (:func:`marlax.policy.load`) in marlax's world and in the reference's, the
    same ``episodes`` per seed in ``mode``: both summaries, and their difference in standard
    errors of the difference (``z``: within about 3 where the two worlds agree). ``ours``
    ``[S, E]``: marlax's returns when already evaluated (``marlax eval`` has them)."""
    from marlax.experiment import runner

    config = loaded.config
    env_id = config.env.id
    name = reference_name(env_id)
    theirs = play(
        env_id,
        loaded.env,
        config.env.options,
        loaded.policy,
        loaded.params,
        episodes,
        mode,
        config.train.seed,
    )["return"]
    if ours is None:
        ours = runner.evaluate_policy(config, loaded.env, loaded.policy, loaded.params, episodes, mode)[
            "return"
        ]
    ours = np.asarray(ours, np.float64)
    se = math.sqrt(ours.var() / ours.size + theirs.var() / theirs.size)
    gap = float(theirs.mean() - ours.mean())
    return {
        "env": env_id,
        "reference": name,
        "mode": mode,
        "episodes_per_seed": episodes,
        "seeds": int(ours.shape[0]),
        "marlax": summarise(ours),
        "in_reference": summarise(theirs),
        "difference": round(gap, 4),
        "z": round(gap / se, 3) if se > 0 else (0.0 if gap == 0 else math.inf),
    }
