"""A multi-agent policy: actor and critic networks, K parameter sets, one assignment.

Parameters carry a leading ``K`` axis (one slice per parameter set). Agent ``i``
uses set ``groups[i]``: the sets are gathered to ``[N, ...]`` and the network is
vmapped over the agent axis, so one code path serves NoPS, FuPS and anything in
between. With ``K = 1`` the shared network is applied to the whole batch
directly, which is cheaper than a gather and a vmap.

The actor may be recurrent (``actor_gru > 0``). Every actor call then takes the
recurrent state ``carry [..., N, H]`` and ``first [...]`` (True where the
observation opens an episode, which zeroes that state) and returns the next
state; a feed-forward actor has ``H = 0`` and the same calls, so rollouts,
evaluation and rendering have one code path. :meth:`sequence_dist` replays a
whole rollout ``[T, B]`` from its starting state, which is how the learner
back-propagates through time.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import distrax
import flax.linen as nn
import jax
import jax.numpy as jnp

from marlax.networks.mlp import Actor, Critic
from marlax.sharing.assignment import Assignment

Params = Any
MASKED_LOGIT = -1e9


def masked_logits(logits: jax.Array, mask: jax.Array | None) -> jax.Array:
    """``logits [..., A]`` with the actions ``mask`` rules out pushed to :data:`MASKED_LOGIT`."""
    return logits if mask is None else jnp.where(mask, logits, MASKED_LOGIT)


@dataclasses.dataclass(frozen=True)
class PolicyConfig:
    """Static description of a policy's networks."""

    obs_dim: int
    action_dim: int
    critic_dim: int
    continuous: bool
    actor_hidden: tuple[int, ...] = (64, 64)
    critic_hidden: tuple[int, ...] = (64, 64)
    activation: str = "tanh"
    actor_gru: int = 0


class Policy:
    """Actor-critic with parameter sharing given by an :class:`Assignment`."""

    def __init__(self, config: PolicyConfig, assignment: Assignment):
        self.config = config
        self.assignment = assignment
        self.actor = Actor(
            config.action_dim, config.actor_hidden, config.activation, config.continuous, config.actor_gru
        )
        self.critic = Critic(config.critic_hidden, config.activation)

    @property
    def num_agents(self) -> int:
        return len(self.assignment.groups)

    @property
    def recurrent(self) -> bool:
        return self.config.actor_gru > 0

    def initial_carry(self, batch_shape: tuple[int, ...] = ()) -> jax.Array:
        """Zero recurrent state ``[*batch_shape, N, H]`` (``H = 0`` for a feed-forward actor)."""
        return jnp.zeros((*batch_shape, self.num_agents, self.config.actor_gru))

    def init(self, key: jax.Array) -> dict[str, Params]:
        """Fresh parameters ``{"actor": [K, ...], "critic": [K, ...]}``."""
        k = self.assignment.num_sets
        actor_key, critic_key = jax.random.split(key)
        obs = jnp.zeros((self.config.obs_dim,))
        carry = jnp.zeros((self.config.actor_gru,))
        crit = jnp.zeros((self.config.critic_dim,))
        actor = jax.vmap(self.actor.init, in_axes=(0, None, None, None))(
            jax.random.split(actor_key, k), obs, carry, jnp.ones((1,))
        )
        critic = jax.vmap(self.critic.init, in_axes=(0, None))(jax.random.split(critic_key, k), crit)
        return {"actor": actor, "critic": critic}

    def _per_agent(self, module: nn.Module, params: Params, *xs: jax.Array, method: Any = None) -> Any:
        """Apply ``module`` (its ``method``, ``__call__`` by default) with each agent's parameter
        set; every input is ``[..., N, F]``."""
        apply = functools.partial(module.apply, method=method)
        lead = xs[0].shape[:-1]
        if self.assignment.num_sets == 1:
            # One shared set: a plain 2-D matmul over all rows is faster on CPU than a
            # dot_general with several batch dimensions.
            shared = jax.tree_util.tree_map(lambda p: p[0], params)
            rows = math.prod(lead)
            out = apply(shared, *(x.reshape(rows, x.shape[-1]) for x in xs))
            return jax.tree_util.tree_map(lambda o: o.reshape(*lead, *o.shape[1:]), out)
        if not self.assignment.is_identity:
            groups = jnp.asarray(self.assignment.groups)
            params = jax.tree_util.tree_map(lambda p: p[groups], params)
        axis = len(lead) - 1
        return jax.vmap(apply, in_axes=(0, *(axis,) * len(xs)), out_axes=axis)(params, *xs)

    def step(
        self, actor_params: Params, obs: jax.Array, carry: jax.Array, first: jax.Array
    ) -> tuple[jax.Array, jax.Array, jax.Array]:
        """One actor step: ``obs [..., N, D]``, ``carry [..., N, H]``, ``first [...]`` ->
        logits or means ``[..., N, A]``, log-stds ``[..., N, A]``, next ``carry``."""
        reset = jnp.broadcast_to(first[..., None, None], (*obs.shape[:-1], 1)).astype(obs.dtype)
        return self._per_agent(self.actor, actor_params, obs, carry, reset)

    def action_params(self, actor_params: Params, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        """``obs [..., N, D]`` -> logits or means and log-stds ``[..., N, A]`` (fresh recurrent state)."""
        lead = obs.shape[:-2]
        out, log_std, _ = self.step(actor_params, obs, self.initial_carry(lead), jnp.ones(lead, bool))
        return out, log_std

    def distribution(
        self, out: jax.Array, log_std: jax.Array, mask: jax.Array | None
    ) -> distrax.Distribution:
        """The action distribution: masked categorical, or diagonal Gaussian."""
        if self.config.continuous:
            return distrax.MultivariateNormalDiag(out, jnp.exp(log_std))
        return distrax.Categorical(logits=masked_logits(out, mask))

    def dist(self, actor_params: Params, obs: jax.Array, mask: jax.Array | None) -> distrax.Distribution:
        """Action distribution for ``obs [..., N, D]`` with ``mask [..., N, A]`` (fresh recurrent state)."""
        out, log_std = self.action_params(actor_params, obs)
        return self.distribution(out, log_std, mask)

    def sequence_params(
        self, actor_params: Params, obs: jax.Array, carry: jax.Array, first: jax.Array
    ) -> tuple[jax.Array, jax.Array]:
        """Logits or means and log-stds ``[T, B, N, A]`` of a rollout ``obs [T, B, N, D]``,
        ``first [T, B]``, replayed from its starting state ``carry [B, N, H]`` (gradients flow
        through time).

        Only the recurrence runs step by step; the MLP, the GRU's input products and the
        output layer each run once on all ``T * B`` rows.
        """
        encoded = self._per_agent(self.actor, actor_params, obs, method=Actor.encode)  # [T, B, N, 3H]
        if not self.recurrent:
            return self._per_agent(self.actor, actor_params, encoded, method=Actor.head)
        resets = jnp.broadcast_to(first[..., None, None], (*obs.shape[:-1], 1)).astype(obs.dtype)

        def body(h, inputs):
            x, reset = inputs
            h = self._per_agent(self.actor, actor_params, h, x, reset, method=Actor.recur)
            return h, h

        _, states = jax.lax.scan(body, carry, (encoded, resets))  # [T, B, N, H]
        return self._per_agent(self.actor, actor_params, states, method=Actor.head)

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
        if self.config.continuous:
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
        shape = (*batch_shape, self.num_agents, self.config.action_dim)
        return jax.random.normal(key, shape) if self.config.continuous else jax.random.gumbel(key, shape)

    def sample_with_noise(
        self, out: jax.Array, log_std: jax.Array, mask: jax.Array | None, noise: jax.Array
    ) -> tuple[jax.Array, jax.Array]:
        """Actions ``[..., N]`` (or ``[..., N, A]``) drawn with :meth:`sampling_noise` ``[..., N, A]``,
        and their log-probabilities ``[..., N]``; the same distribution as :meth:`distribution`."""
        if self.config.continuous:
            action = out + jnp.exp(log_std) * noise
        else:
            action = jnp.argmax(masked_logits(out, mask) + noise, axis=-1).astype(jnp.int32)
        return action, self.log_prob_entropy(out, log_std, mask, action)[0]

    def act(
        self,
        actor_params: Params,
        key: jax.Array,
        obs: jax.Array,
        mask: jax.Array | None,
        carry: jax.Array,
        first: jax.Array,
        greedy: bool = False,
    ) -> tuple[jax.Array, jax.Array]:
        """Actions ``[..., N]`` (or ``[..., N, A]``), sampled or most likely, and the next ``carry``."""
        out, log_std, carry = self.step(actor_params, obs, carry, first)
        if greedy:
            return self.most_likely(out, mask), carry
        return self.distribution(out, log_std, mask).sample(seed=key), carry

    def most_likely(self, out: jax.Array, mask: jax.Array | None) -> jax.Array:
        """Argmax of masked logits, or the Gaussian mean ``out`` itself."""
        if self.config.continuous:
            return out
        return jnp.argmax(masked_logits(out, mask), axis=-1).astype(jnp.int32)

    def value(self, critic_params: Params, critic_in: jax.Array) -> jax.Array:
        """``critic_in [..., N, C]`` -> values ``[..., N]``."""
        return self._per_agent(self.critic, critic_params, critic_in)

    def greedy(self, actor_params: Params, obs: jax.Array, mask: jax.Array | None) -> jax.Array:
        """Most likely action (fresh recurrent state): argmax of masked logits, or the Gaussian mean."""
        return self.most_likely(self.action_params(actor_params, obs)[0], mask)
