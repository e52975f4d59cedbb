"""A multi-agent policy: a registered network, its sharing assignment, and its action head.

The network (:mod:`marlax.networks.base`) sees the whole team of a step and
returns per-agent action parameters and values; the policy adds what every
network shares: the one-hot agent id the scheme may append to each
observation, the critic's input (the observation, or the global state with a
one-hot id), the masked categorical or diagonal Gaussian head and sampling.

The actor may be recurrent (``carry_size > 0``). Every actor call then takes the
recurrent state ``carry [..., N, H]`` and ``first [...]`` (True where the
observation opens an episode, which zeroes that state) and returns the next
state; a feed-forward actor has ``H = 0`` and the same calls, so rollouts,
evaluation and rendering have one code path. :meth:`Policy.sequence_params`
replays a whole rollout ``[T, B]`` from its starting state, which is how a
learner back-propagates through time.

Observations given to a policy are the world's own (``env.step``'s ``obs``);
the agent id, when the scheme asks for one, is appended here, so a policy
loaded from a run acts on a world's observations directly.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import distrax
import jax
import jax.numpy as jnp
from flax import struct

from marlax.envs.core import Entities, MultiAgentEnv
from marlax.envs.core import make as make_env
from marlax.envs.wrappers import append_agent_id
from marlax.errors import MarlaxError
from marlax.networks.base import Network, NetworkInputs
from marlax.registry import NETWORKS
from marlax.sharing.assignment import Assignment, resolve

Params = Any
MASKED_LOGIT = -1e9


def masked_logits(logits: jax.Array, mask: jax.Array | None) -> jax.Array:
    """``logits [..., A]`` with the actions ``mask`` rules out pushed to :data:`MASKED_LOGIT`."""
    return logits if mask is None else jnp.where(mask, logits, MASKED_LOGIT)


@struct.dataclass
class PolicyOutput:
    """What :meth:`Policy.apply` returns: the action distribution ``[..., N]`` (batch shape; events
    ``[A]`` for a Gaussian), its logits or means ``[..., N, A]``, the values ``[..., N]`` and the
    next recurrent state ``[..., N, H]``."""

    dist: distrax.Distribution
    logits: jax.Array
    value: jax.Array
    carry: jax.Array


class Policy:
    """A network, its sharing assignment and its action head; pure ``init`` and ``apply``.

    Attributes:
        network: the registered network (:class:`~marlax.networks.base.Network`).
        assignment: agent -> parameter set, and whether an agent id is appended.
        num_agents, action_dim, continuous: the action space (padded ``A``).
        centralised: the critic reads the global state (with a one-hot id) instead of the
            agent's observation.
    """

    def __init__(
        self,
        network: Network,
        assignment: Assignment,
        action_dim: int,
        continuous: bool,
        centralised: bool = False,
    ):
        self.network = network
        self.assignment = assignment
        self.action_dim = action_dim
        self.continuous = continuous
        self.centralised = centralised

    @property
    def num_agents(self) -> int:
        return len(self.assignment.groups)

    @property
    def recurrent(self) -> bool:
        return self.network.carry_size > 0

    @property
    def needs_entities(self) -> bool:
        """Whether the network reads the world's entities (callers then pass ``entities``)."""
        return self.network.needs_entities

    def initial_carry(self, batch_shape: tuple[int, ...] = ()) -> jax.Array:
        """Zero recurrent state ``[*batch_shape, N, H]`` (``H = 0`` for a feed-forward actor)."""
        return jnp.zeros((*batch_shape, self.num_agents, self.network.carry_size))

    def init(self, key: jax.Array) -> dict[str, Params]:
        """Fresh parameters ``{"actor": ..., "critic": ...}``."""
        return self.network.init(key)

    def with_id(self, obs: jax.Array) -> jax.Array:
        """``obs [..., N, D]`` with a one-hot agent id appended when the scheme asks for one."""
        return append_agent_id(obs) if self.assignment.agent_id else obs

    def critic_input(self, obs: jax.Array, global_state: jax.Array | None = None) -> jax.Array:
        """``[..., N, C]``: the observation (with the agent id where the scheme appends it), or for a
        centralised critic the global state ``[..., S]`` with a one-hot id."""
        if not self.centralised:
            return self.with_id(obs)
        if global_state is None:
            raise MarlaxError("a centralised critic needs the global state (pass state=env.global_state(s))")
        state = jnp.broadcast_to(global_state[..., None, :], (*obs.shape[:-1], global_state.shape[-1]))
        return append_agent_id(state.astype(obs.dtype))

    def step(
        self,
        actor_params: Params,
        obs: jax.Array,
        carry: jax.Array,
        first: jax.Array,
        entities: Entities | None = None,
    ) -> tuple[jax.Array, jax.Array, jax.Array]:
        """One actor step: ``obs [..., N, D]``, ``carry [..., N, H]``, ``first [...]`` ->
        logits or means ``[..., N, A]``, log-stds ``[..., N, A]``, next ``carry``."""
        return self.network.actor(actor_params, self.with_id(obs), carry, first, entities)

    def action_params(
        self, actor_params: Params, obs: jax.Array, entities: Entities | None = None
    ) -> tuple[jax.Array, jax.Array]:
        """``obs [..., N, D]`` -> logits or means and log-stds ``[..., N, A]`` (fresh recurrent state)."""
        lead = obs.shape[:-2]
        out, log_std, _ = self.step(
            actor_params, obs, self.initial_carry(lead), jnp.ones(lead, bool), entities
        )
        return out, log_std

    def sequence_params(
        self,
        actor_params: Params,
        obs: jax.Array,
        carry: jax.Array,
        first: jax.Array,
        entities: Entities | None = None,
    ) -> tuple[jax.Array, jax.Array]:
        """Logits or means and log-stds ``[T, B, N, A]`` of a rollout ``obs [T, B, N, D]``,
        ``first [T, B]``, replayed from its starting state ``carry [B, N, H]`` (gradients flow
        through time)."""
        return self.network.actor_sequence(actor_params, self.with_id(obs), carry, first, entities)

    def value(
        self, critic_params: Params, critic_in: jax.Array, entities: Entities | None = None
    ) -> jax.Array:
        """``critic_in [..., N, C]`` (from :meth:`critic_input`) -> values ``[..., N]``."""
        return self.network.critic(critic_params, critic_in, entities)

    def values(
        self, params: dict[str, Params], critic_in: jax.Array, entities: Entities | None = None
    ) -> jax.Array:
        """Values ``[..., N]`` from the whole parameters ``{"actor", "critic"}``: :meth:`value` of the
        critic's, unless the network's critic reads the actor's parameters too (MAT's encoder)."""
        return self.value(params["critic"], critic_in, entities)

    def apply(
        self,
        params: dict[str, Params],
        obs: jax.Array,
        mask: jax.Array | None = None,
        entities: Entities | None = None,
        carry: jax.Array | None = None,
        state: jax.Array | None = None,
        first: jax.Array | None = None,
    ) -> PolicyOutput:
        """The action distribution and values for ``obs [..., N, D]`` (a world's observations).

        ``mask [..., N, A]``: the actions each agent has (None: all). ``entities``: the world's
        entities, for networks that read them. ``carry [..., N, H]``: a recurrent actor's state
        (None: a fresh one; ``first`` then defaults to True, else False). ``state [..., S]``: the
        global state, which a centralised critic needs.
        """
        lead = obs.shape[:-2]
        if carry is None:
            carry = self.initial_carry(lead)
            first = jnp.ones(lead, bool) if first is None else first
        first = jnp.zeros(lead, bool) if first is None else first
        out, log_std, carry = self.step(params["actor"], obs, carry, first, entities)
        value = self.values(params, self.critic_input(obs, state), entities)
        return PolicyOutput(self.distribution(out, log_std, mask), out, value, carry)

    def distribution(
        self, out: jax.Array, log_std: jax.Array, mask: jax.Array | None
    ) -> distrax.Distribution:
        """The action distribution: masked categorical, or diagonal Gaussian."""
        if self.continuous:
            return distrax.MultivariateNormalDiag(out, jnp.exp(log_std))
        return distrax.Categorical(logits=masked_logits(out, mask))

    def dist(
        self, actor_params: Params, obs: jax.Array, mask: jax.Array | None, entities: Entities | None = None
    ) -> distrax.Distribution:
        """Action distribution for ``obs [..., N, D]`` with ``mask [..., N, A]`` (fresh recurrent state)."""
        out, log_std = self.action_params(actor_params, obs, entities)
        return self.distribution(out, log_std, mask)

    def sequence_dist(
        self,
        actor_params: Params,
        obs: jax.Array,
        mask: jax.Array | None,
        carry: jax.Array,
        first: jax.Array,
    ) -> distrax.Distribution:
        """Distributions ``[T, B, N]`` of a rollout (see :meth:`sequence_params`)."""
        return self.distribution(*self.sequence_params(actor_params, obs, carry, first), mask)

    def log_prob_entropy(
        self, out: jax.Array, log_std: jax.Array, mask: jax.Array | None, action: jax.Array
    ) -> tuple[jax.Array, jax.Array]:
        """``log pi(action)`` and the entropy, both ``[...]``, of the distribution of ``out``.

        Discrete heads compute one log-softmax for both (what the learner's loss
        needs at every gradient step); it equals the masked categorical's values.
        """
        if self.continuous:
            dist = self.distribution(out, log_std, mask)
            return dist.log_prob(action), dist.entropy()
        log_p = jax.nn.log_softmax(masked_logits(out, mask))
        chosen = jnp.take_along_axis(log_p, action[..., None].astype(jnp.int32), axis=-1)[..., 0]
        return chosen, -jnp.sum(jnp.exp(log_p) * log_p, axis=-1)

    def sampling_noise(self, key: jax.Array, batch_shape: tuple[int, ...]) -> jax.Array:
        """Noise ``[*batch_shape, N, A]`` that :meth:`sample_with_noise` turns into actions: standard
        Gumbel for a categorical head (Gumbel-max sampling), standard normal for a Gaussian one.

        A rollout draws the noise of all its steps in one call, outside its loop: one large
        random-number kernel instead of one small one (and its key splitting) per step.
        """
        shape = (*batch_shape, self.num_agents, self.action_dim)
        return jax.random.normal(key, shape) if self.continuous else jax.random.gumbel(key, shape)

    def sample_with_noise(
        self, out: jax.Array, log_std: jax.Array, mask: jax.Array | None, noise: jax.Array
    ) -> tuple[jax.Array, jax.Array]:
        """Actions ``[..., N]`` (or ``[..., N, A]``) drawn with :meth:`sampling_noise` ``[..., N, A]``,
        and their log-probabilities ``[..., N]``; the same distribution as :meth:`distribution`."""
        if self.continuous:
            action = out + jnp.exp(log_std) * noise
        else:
            action = jnp.argmax(masked_logits(out, mask) + noise, axis=-1).astype(jnp.int32)
        return action, self.log_prob_entropy(out, log_std, mask, action)[0]

    def sample_step(
        self,
        actor_params: Params,
        obs: jax.Array,
        carry: jax.Array,
        first: jax.Array,
        mask: jax.Array | None,
        noise: jax.Array,
        entities: Entities | None = None,
    ) -> tuple[jax.Array, jax.Array, jax.Array]:
        """One actor step that samples with :meth:`sampling_noise` ``[..., N, A]``: actions ``[..., N]``
        (or ``[..., N, A]``), their log-probabilities ``[..., N]`` and the next ``carry`` (an
        autoregressive policy samples agent by agent inside; this one samples all agents at once)."""
        out, log_std, carry = self.step(actor_params, obs, carry, first, entities)
        action, log_prob = self.sample_with_noise(out, log_std, mask, noise)
        return action, log_prob, carry

    def evaluate_actions(
        self,
        actor_params: Params,
        obs: jax.Array,
        mask: jax.Array | None,
        action: jax.Array,
        entities: Entities | None = None,
    ) -> tuple[jax.Array, jax.Array]:
        """``log pi(action)`` and the entropy ``[..., N]`` of a feed-forward actor's distributions for
        ``obs [..., N, D]`` (an autoregressive policy conditions agent ``i`` on ``action[..., :i]``)."""
        out, log_std = self.action_params(actor_params, obs, entities)
        return self.log_prob_entropy(out, log_std, mask, action)

    def act(
        self,
        actor_params: Params,
        key: jax.Array,
        obs: jax.Array,
        mask: jax.Array | None,
        carry: jax.Array,
        first: jax.Array,
        greedy: bool = False,
        entities: Entities | None = None,
    ) -> tuple[jax.Array, jax.Array]:
        """Actions ``[..., N]`` (or ``[..., N, A]``), sampled or most likely, and the next ``carry``."""
        out, log_std, carry = self.step(actor_params, obs, carry, first, entities)
        if greedy:
            return self.most_likely(out, mask), carry
        return self.distribution(out, log_std, mask).sample(seed=key), carry

    def most_likely(self, out: jax.Array, mask: jax.Array | None) -> jax.Array:
        """Argmax of masked logits, or the Gaussian mean ``out`` itself."""
        if self.continuous:
            return out
        return jnp.argmax(masked_logits(out, mask), axis=-1).astype(jnp.int32)

    def greedy(
        self, actor_params: Params, obs: jax.Array, mask: jax.Array | None, entities: Entities | None = None
    ) -> jax.Array:
        """Most likely action (fresh recurrent state): argmax of masked logits, or the Gaussian mean."""
        return self.most_likely(self.action_params(actor_params, obs, entities)[0], mask)


def build(env: MultiAgentEnv, network: Any, assignment: Assignment, centralised: bool = False) -> Policy:
    """The policy for world ``env`` with network config ``network`` (a registered kind's section,
    e.g. :class:`~marlax.networks.per_agent.MLPConfig`), ``assignment`` and the critic input."""
    spec = env.spec
    entry = NETWORKS.get(network.kind)
    obs_dim = spec.obs_dim + (spec.num_agents if assignment.agent_id else 0)
    critic_dim = spec.state_dim + spec.num_agents if centralised else obs_dim
    inputs = NetworkInputs(env, obs_dim, spec.action_dim, critic_dim, not spec.discrete, assignment)
    net = entry.build(network, inputs)
    check = getattr(net, "check_sharing", None)
    if check is not None:
        check(assignment)
    policy_class = getattr(net, "policy_class", Policy)  # a network that acts its own way (MAT)
    return policy_class(net, assignment, spec.action_dim, not spec.discrete, centralised)


CRITICS = ("independent", "centralised")


def make(
    env: MultiAgentEnv | str,
    network: str = "mlp",
    sharing: str | list[int] | Assignment = "full",
    critic: str = "independent",
    **options: Any,
) -> Policy:
    """A policy for ``env`` (a world, or a registered id) with the network kind ``network`` (its
    section's fields as ``options``, e.g. ``actor_hidden=(32,)``), a sharing scheme and a critic
    (``independent``: each agent's observation; ``centralised``: the global state).

    Public as :func:`marlax.policy.make`."""
    if isinstance(env, str):
        env = make_env(env)
    if critic not in CRITICS:
        raise MarlaxError(f"unknown critic {critic!r}; allowed: {', '.join(CRITICS)}")
    entry = NETWORKS.get(network)
    names = {f.name for f in dataclasses.fields(entry.config)} - {"kind"}
    unknown = sorted(set(options) - names)
    if unknown:
        raise MarlaxError(
            f"network {network!r} has no option {unknown[0]!r}; its options: {', '.join(sorted(names))}"
        )
    section = entry.config(**options)
    assignment = sharing if isinstance(sharing, Assignment) else resolve(sharing, env.spec)
    return build(env, section, assignment, centralised=critic == "centralised")


def from_config(
    config: Any, env: MultiAgentEnv | None = None, assignment: Assignment | None = None
) -> tuple[Policy, MultiAgentEnv]:
    """The policy an experiment config trains (and its world, built unless given); public as
    :func:`marlax.policy.from_config`.

    ``config`` is read for its ``env``, ``network``, ``sharing`` and ``algo`` sections only.
    ``assignment`` overrides ``sharing.scheme``; ``sharing.scheme=seps`` needs it (the groups
    its pre-training stage found: the runner passes them, :func:`marlax.policy.load` reads
    ``seps.json``).
    """
    env = env or make_env(config.env.id, **config.env.options)
    if assignment is None:
        assignment = resolve(config.sharing.scheme, env.spec)
    elif len(assignment.groups) != env.spec.num_agents:
        raise MarlaxError(
            f"the assignment has {len(assignment.groups)} agents, the environment {env.spec.num_agents}"
        )
    centralised = getattr(config.algo, "critic", "independent") == "centralised"
    policy = build(env, config.network, assignment, centralised=centralised)
    # A learner whose policy acts through another head (SAC's tanh-squashed Gaussian, IQL's
    # epsilon-greedy Q-values) adapts it here, so a loaded run acts as it trained.
    adapt = getattr(config.algo, "adapt_policy", None)
    return (policy if adapt is None else adapt(policy, env, config)), env


@dataclasses.dataclass(frozen=True)
class PolicyConfig:
    """Sizes of an MLP policy built without a world (:func:`mlp_policy`); ``obs_dim`` is the
    network's input size (agent id included)."""

    obs_dim: int
    action_dim: int
    critic_dim: int
    continuous: bool
    actor_hidden: tuple[int, ...] = (64, 64)
    critic_hidden: tuple[int, ...] = (64, 64)
    activation: str = "tanh"
    actor_gru: int = 0


def mlp_policy(config: PolicyConfig, assignment: Assignment) -> Policy:
    """A per-agent MLP policy of the given sizes, with no world behind it (tests, tools)."""
    from marlax.networks.per_agent import MLPConfig
    from marlax.networks.per_agent import build as build_mlp

    options = MLPConfig(
        actor_hidden=config.actor_hidden,
        critic_hidden=config.critic_hidden,
        activation=config.activation,  # type: ignore[arg-type]
        actor_gru=config.actor_gru,
    )
    inputs = NetworkInputs(
        None, config.obs_dim, config.action_dim, config.critic_dim, config.continuous, assignment
    )  # type: ignore[arg-type]
    return Policy(build_mlp(options, inputs), assignment, config.action_dim, config.continuous)
