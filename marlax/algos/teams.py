"""Teams that learn against each other: one learner per team, all in one compiled program.

``algo.name=teams`` splits the world's agents into teams (``algo.teams``), each
either learning with a registered learner of its own (its own ``algo``
section and, optionally, its own ``network`` and ``sharing``; the experiment's
are the defaults) or acting by a script (:data:`marlax.envs.scripted.SCRIPTS`).
Each team receives its own agents' rewards, as the world pays them (for
simple_tag: predators the capture reward, prey its negative)::

    algo:
      name: teams
      teams:
        - {name: predators, type: 0, algo: {name: sac, lr: 3.0e-4}}
        - {name: prey, type: 1, algo: {name: ppo}}
        # or a scripted team: {name: prey, agents: [4, 5], script: flee}

One update of ``teams`` is one update of every learning team, in the order
listed. Each team's learner is the registered learner itself, run on a
:class:`~marlax.envs.scripted.TeamView` of the world (its own environment
copies) in which the other teams act by their policies' current parameters
(sampled actions), so a team always plays against the latest others; the
teams' states travel together as one pytree, so checkpoints, resume and the
seed ``vmap`` are the runner's as for any learner. ``env_steps`` counts every
team's environment steps; ``episode_return`` is the first learning team's, and
every team's metrics are logged as ``<team>_<metric>``. Evaluation plays the
whole world with every team's policy (:class:`TeamPolicy`) and adds each team's
return (``return_<team>``) to ``eval.csv``.

Departures and limits: teams do not train data-parallel (seeds are sharded
over devices instead); recurrent actors cannot be another team's opponent
(their recurrent state is not tracked across the others' steps), so every
team's actor is feed-forward; ``sharing.scheme=seps`` is not available inside
teams (its pre-training stage is the run's, not a team's).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from marlax.algos.base import Placement, checkpointed, resumed, scan_updates
from marlax.envs.core import Entities, MultiAgentEnv
from marlax.envs.scripted import TeamView, check_members, reorder, script
from marlax.errors import MarlaxError
from marlax.fields import apply, check, doc
from marlax.registry import LEARNERS

TEAM_KEYS = ("name", "agents", "type", "script", "algo", "network", "sharing")


@dataclasses.dataclass(frozen=True)
class TeamSpec:
    """One entry of ``algo.teams``: who (``agents`` or ``type``), and how it acts (``script``, or its
    ``algo`` section with ``overrides`` of the ``network``/``sharing`` sections)."""

    name: str
    agents: tuple[int, ...] | None
    type: int | None
    script: str | None
    algo: Any
    overrides: Mapping[str, Any]

    def members(self, agent_types: tuple[int, ...]) -> tuple[int, ...]:
        """The agent indices of this team in a world with ``agent_types``."""
        if self.agents is not None:
            return self.agents
        found = tuple(i for i, t in enumerate(agent_types) if t == self.type)
        if not found:
            raise MarlaxError(
                f"team {self.name!r}: no agent has type {self.type}; "
                f"the world's types: {sorted(set(agent_types))}"
            )
        return found


def parse_team(index: int, raw: Any) -> TeamSpec:
    """``algo.teams[index]`` as a :class:`TeamSpec`; a one-line error names what is wrong."""
    where = f"algo.teams[{index}]"
    if not isinstance(raw, Mapping):
        raise MarlaxError(f"{where} must be a mapping with agents or type, and script or algo; got {raw!r}")
    unknown = sorted(set(raw) - set(TEAM_KEYS))
    if unknown:
        raise MarlaxError(f"{where} has no key {unknown[0]!r}; allowed: {', '.join(TEAM_KEYS)}")
    name = str(raw.get("name", f"team{index}"))
    check(name.isidentifier(), f"{where}.name must be a plain name (letters, digits, _), got {name!r}")
    check(
        ("agents" in raw) != ("type" in raw),
        f"{where}: give exactly one of agents (a list of indices) and type (an agent type)",
    )
    agents = raw.get("agents")
    if agents is not None:
        if isinstance(agents, (str, int)) or not all(isinstance(a, int) for a in agents):
            raise MarlaxError(f"{where}.agents must be a list of agent indices, got {agents!r}")
        agents = tuple(agents)
    kind = raw.get("type")
    if kind is not None and (isinstance(kind, bool) or not isinstance(kind, int)):
        raise MarlaxError(f"{where}.type must be an agent type (an integer), got {kind!r}")
    learning = [k for k in ("algo", "network", "sharing") if k in raw]
    if "script" in raw:
        if learning:
            raise MarlaxError(f"{where}: a scripted team learns nothing; drop {learning[0]} or script")
        return TeamSpec(name, agents, kind, str(raw["script"]), None, {})
    section = dict(raw.get("algo", {}))
    learner = section.setdefault("name", "ppo")
    if learner == "teams":
        raise MarlaxError(f"{where}.algo.name: a team cannot itself be split into teams")
    entry = LEARNERS.get(learner)
    algo = apply(entry.config(), section, f"{where}.algo.")
    return TeamSpec(name, agents, kind, None, algo, {k: raw[k] for k in ("network", "sharing") if k in raw})


@dataclasses.dataclass(frozen=True)
class TeamsConfig:
    """``algo.name=teams``: the teams and their learners (see :mod:`marlax.algos.teams`)."""

    name: str = doc("teams", "learner (see `marlax train --help` for every learner's section)")
    teams: tuple[dict[str, Any], ...] = doc(
        (),
        "the teams, each {name, agents: [indices] or type: T, and script: random|flee or its own "
        "algo: {name: ..., ...} (optional network, sharing)}",
    )

    def __post_init__(self) -> None:
        names = [s.name for s in self.specs]  # parses (and checks) every team once
        check(len(set(names)) == len(names), f"algo.teams: team names must differ, got {names}")

    @functools.cached_property
    def specs(self) -> tuple[TeamSpec, ...]:
        """The parsed teams."""
        return tuple(parse_team(i, raw) for i, raw in enumerate(self.teams))

    @property
    def learning(self) -> tuple[TeamSpec, ...]:
        return tuple(s for s in self.specs if s.algo is not None)

    @property
    def num_envs(self) -> int:
        """The first learning team's environment copies (each team has its own)."""
        return self.learning[0].algo.num_envs if self.learning else 1

    @property
    def batch_steps(self) -> int:
        """Environment steps per update: every learning team's own, summed."""
        return sum(s.algo.batch_steps for s in self.learning) or 1

    def splits_over(self, shards: int, config: Any) -> bool:
        """Teams never train data-parallel (seeds are sharded over devices instead)."""
        return False

    def check_with(self, config: Any) -> None:
        check(
            len(self.specs) >= 2,
            "algo.name=teams needs algo.teams: at least two teams, e.g. "
            "[{type: 0, algo: {name: ppo}}, {type: 1, script: random}]",
        )
        check(len(self.learning) >= 1, "algo.teams: at least one team must learn (give it an algo)")
        check(
            config.sharing.scheme != "seps",
            "sharing.scheme=seps is not available with algo.name=teams; give each team its own sharing",
        )
        for spec in self.learning:
            team = team_config(config, spec)
            if getattr(team.network, "actor_gru", 0):
                raise MarlaxError(
                    f"team {spec.name!r}: teams need feed-forward actors (network.actor_gru=0), since "
                    "another team's recurrent state is not tracked"
                )
            if team.sharing.scheme == "seps":
                raise MarlaxError(f"team {spec.name!r}: sharing.scheme=seps is not available inside teams")

    def adapt_policy(self, policy: Any, env: MultiAgentEnv, config: Any) -> TeamPolicy:
        """The whole world's policy: every team's own (what evaluation and ``policy.load`` use)."""
        return TeamPolicy.build(config, env)

    def eval_columns(self, agent_return: np.ndarray, env: MultiAgentEnv) -> dict[str, np.ndarray]:
        """``{"return_<team>": [..., B]}``: each team's return, summed over its agents, from
        ``agent_return [..., B, N]``."""
        return {
            f"return_{s.name}": agent_return[..., list(s.members(env.spec.agent_types))].sum(-1)
            for s in self.specs
        }


def team_config(config: Any, spec: TeamSpec) -> Any:
    """The experiment config team ``spec`` trains with: its algo section, its network and sharing
    overrides, and the run's length in updates (one team update per update of the teams)."""
    train = dataclasses.replace(
        config.train, total_steps=None, total_updates=config.num_updates, chunk_updates=1, eval_every=0
    )
    base = dataclasses.replace(config, algo=spec.algo, train=train)
    return apply(base, spec.overrides) if spec.overrides else base


@dataclasses.dataclass(frozen=True)
class Member:
    """A team as the whole world's policy sees it: its agents and its policy or script."""

    name: str
    members: tuple[int, ...]
    order: np.ndarray  # entity order with the team's agents first
    obs_dim: int
    action_dim: int
    policy: Any = None  # the learner's policy (None: scripted)
    script: Any = None
    config: Any = None  # the team's experiment config (None: scripted)


class TeamPolicy:
    """Every team's policy over the whole world: the learning teams' parameters are
    ``{"actor": (one per learning team), "critic": (...)}``.

    It acts on one world's observation ``obs [N, D]`` at a time (vmap for batches) and is
    feed-forward (``carry`` has size 0).
    """

    def __init__(self, env: MultiAgentEnv, teams: tuple[Member, ...]):
        self.env = env
        self.teams = teams
        self.learning = tuple(i for i, m in enumerate(teams) if m.policy is not None)
        spec = env.spec
        self.action_dim = spec.action_dim
        self.continuous = not spec.discrete
        self.centralised = False
        self.recurrent = False
        self.num_agents = spec.num_agents

    @classmethod
    def build(cls, config: Any, env: MultiAgentEnv) -> TeamPolicy:
        from marlax.networks.policy import from_config

        specs = config.algo.specs
        teams = []
        seen: dict[int, str] = {}
        for spec in specs:
            members = check_members(spec.members(env.spec.agent_types), env.spec, f"team {spec.name!r}")
            for i in members:
                if i in seen:
                    raise MarlaxError(f"agent {i} is in two teams, {seen[i]!r} and {spec.name!r}")
                seen[i] = spec.name
            view = TeamView(env, members, None)
            rest = [i for i in range(env.spec.num_agents) if i not in members]
            common = (
                spec.name,
                members,
                np.asarray([*members, *rest]),
                view.spec.obs_dim,
                view.spec.action_dim,
            )
            if spec.algo is None:
                teams.append(Member(*common, script=script(spec.script, env)))
            else:
                team = team_config(config, spec)
                policy, _ = from_config(team, view)
                if policy.recurrent:
                    raise MarlaxError(
                        f"team {spec.name!r}: teams need feed-forward actors (network.actor_gru=0)"
                    )
                teams.append(Member(*common, policy=policy, config=team))
        missing = [i for i in range(env.spec.num_agents) if i not in seen]
        if missing:
            raise MarlaxError(f"agent {missing[0]} is in no team; every agent of {env.spec.name} needs one")
        return cls(env, tuple(teams))

    @property
    def needs_entities(self) -> bool:
        return any(self._needs_entities(m) for m in self.teams)

    @staticmethod
    def _needs_entities(member: Member) -> bool:
        source = member.script if member.policy is None else member.policy
        return bool(source.needs_entities)

    def initial_carry(self, batch_shape: tuple[int, ...] = ()) -> jax.Array:
        return jnp.zeros((*batch_shape, self.num_agents, 0))

    def init(self, key: jax.Array) -> dict[str, tuple[Any, ...]]:
        keys = jax.random.split(key, len(self.teams))
        params = [self.teams[t].policy.init(keys[t]) for t in self.learning]
        return {"actor": tuple(p["actor"] for p in params), "critic": tuple(p["critic"] for p in params)}

    def act_team(
        self,
        t: int,
        actor_params: tuple[Any, ...],
        key: jax.Array,
        obs: jax.Array,
        mask: jax.Array,
        entities: Entities | None,
        greedy: bool = False,
    ) -> jax.Array:
        """Team ``t``'s actions (its rows, padded to the world's action size) in world state
        ``obs [N, D]``, ``mask [N, A]``, ``entities`` (the world's)."""
        member = self.teams[t]
        if member.policy is None:
            return member.script.act(key, self.env, obs, mask, entities)[np.asarray(member.members)]
        rows = np.asarray(member.members)
        own = None
        if member.policy.needs_entities:
            own = jax.tree_util.tree_map(lambda x: reorder(x, member.order), entities)
        n = len(rows)
        action, _ = member.policy.act(
            actor_params[self.learning.index(t)],
            key,
            obs[rows, : member.obs_dim],
            mask[rows, : member.action_dim],
            jnp.zeros((n, 0)),
            jnp.ones((), bool),
            greedy=greedy,
            entities=own,
        )
        if not self.continuous:
            return action.astype(jnp.int32)
        space = self.env.spec.action_spaces[0]
        action = jnp.clip(action, space.low, space.high)
        return jnp.pad(action, ((0, 0), (0, self.action_dim - action.shape[-1])))

    def _actions(self, teams, actor_params, key, obs, mask, entities, greedy=False) -> jax.Array:
        if self.continuous:
            full = jnp.zeros((self.num_agents, self.action_dim), jnp.float32)
        else:
            full = jnp.zeros((self.num_agents,), jnp.int32)
        keys = jax.random.split(key, len(self.teams))
        for t in teams:
            rows = np.asarray(self.teams[t].members)
            full = full.at[rows].set(self.act_team(t, actor_params, keys[t], obs, mask, entities, greedy))
        return full

    def act(self, actor_params, key, obs, mask, carry, first, greedy=False, entities=None):
        """Every agent's action ``[N]`` (or ``[N, A]``) and the (empty) carry."""
        mask = MultiAgentEnv.action_mask(self.env, None) if mask is None else mask  # padding only
        return self._actions(range(len(self.teams)), actor_params, key, obs, mask, entities, greedy), carry

    def others(self, t: int, actor_params: tuple[Any, ...]):
        """The other teams' actor for team ``t``'s :class:`TeamView` (sampled actions)."""
        teams = [u for u in range(len(self.teams)) if u != t]

        def act(key, obs, mask, entities):
            return self._actions(teams, actor_params, key, obs, mask, entities)

        return act

    def others_need_entities(self, t: int) -> bool:
        return any(self._needs_entities(m) for u, m in enumerate(self.teams) if u != t)


@struct.dataclass
class TeamsState:
    """``params``: what :class:`TeamPolicy` acts with (copied from the teams' states after every
    update); ``teams``: each learning team's own learner state."""

    params: Any
    teams: tuple[Any, ...]


class Teams:
    """The teams learner (see the module docstring); a :class:`~marlax.algos.base.Learner`."""

    def __init__(self, config: Any, env: MultiAgentEnv, policy: TeamPolicy, placement: Placement):
        self.config = config
        self.env = env
        self.policy = policy
        self.placement = placement
        self.chunk_updates = config.chunk_updates
        # Each learning team's learner without opponents: what initialises its state and decides
        # what its checkpoints hold (built once; updates build their own, with the opponents).
        self.templates = [self._learner(t, None) for t in policy.learning]
        names = [policy.teams[t].name for t in policy.learning]
        self.metric_names = (
            "env_steps",
            "episode_return",
            *(
                f"{n}_{m}"
                for n, learner in zip(names, self.templates, strict=True)
                for m in learner.metric_names
            ),
        )
        self.finite_metrics = tuple(
            f"{n}_{m}"
            for n, learner in zip(names, self.templates, strict=True)
            for m in learner.finite_metrics
        )

    def _learner(self, t: int, actor_params: tuple[Any, ...] | None) -> Any:
        """Team ``t``'s learner on its view of the world, the others acting with ``actor_params``
        (None: a learner that can only initialise, since nobody acts for the others)."""
        member = self.policy.teams[t]
        others = None if actor_params is None else self.policy.others(t, actor_params)
        view = TeamView(self.env, member.members, others, self.policy.others_need_entities(t))
        return LEARNERS.get(member.config.algo.name).build(member.config, view, self.placement)

    def _params(self, states: tuple[Any, ...]) -> dict[str, tuple[Any, ...]]:
        return {
            "actor": tuple(s.params["actor"] for s in states),
            "critic": tuple(s.params["critic"] for s in states),
        }

    def init(self, key: jax.Array) -> TeamsState:
        keys = jax.random.split(key, len(self.policy.learning))
        states = tuple(learner.init(k) for learner, k in zip(self.templates, keys, strict=True))
        return TeamsState(self._params(states), states)

    def update(self, state: TeamsState) -> tuple[TeamsState, dict[str, jax.Array]]:
        """One update of every learning team, in order, each against the others' latest actors."""
        states = list(state.teams)
        metrics: dict[str, jax.Array] = {}
        steps = []
        for j, t in enumerate(self.policy.learning):
            learner = self._learner(t, tuple(s.params["actor"] for s in states))
            states[j], mine = learner.update(states[j])
            name = self.policy.teams[t].name
            metrics.update({f"{name}_{k}": v for k, v in mine.items()})
            steps.append(mine["env_steps"])
        first = self.policy.teams[self.policy.learning[0]].name
        metrics["env_steps"] = functools.reduce(jnp.add, steps)
        metrics["episode_return"] = metrics[f"{first}_episode_return"]
        states_t = tuple(states)
        return TeamsState(self._params(states_t), states_t), metrics

    def update_chunk(self, state: TeamsState, active: jax.Array | None = None) -> tuple[TeamsState, dict]:
        return scan_updates(self.update, state, active, self.chunk_updates)

    def checkpointed(self, state: TeamsState) -> TeamsState:
        """Each team's learner decides what of its state a checkpoint holds."""
        teams = tuple(
            checkpointed(learner, s) for learner, s in zip(self.templates, state.teams, strict=True)
        )
        return state.replace(teams=teams)

    def resumed(self, saved: TeamsState, fresh: TeamsState) -> TeamsState:
        teams = tuple(
            resumed(learner, s, f)
            for learner, s, f in zip(self.templates, saved.teams, fresh.teams, strict=True)
        )
        return saved.replace(teams=teams)


def build(config: Any, env: MultiAgentEnv, placement: Placement | None = None) -> Teams:
    """The teams learner for ``config`` on world ``env`` (see :mod:`marlax.algos.base`)."""
    placement = placement or Placement()
    return Teams(config, env, TeamPolicy.build(config, env), placement)


LEARNERS.register(
    "teams", TeamsConfig, build, "teams with their own learners (or scripts) against each other"
)
