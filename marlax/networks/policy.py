"""A multi-agent policy: actor and critic networks, K parameter sets, one assignment.

Parameters carry a leading ``K`` axis (one slice per parameter set). Agent ``i``
uses set ``groups[i]``: the sets are gathered to ``[N, ...]`` and the network is
vmapped over the agent axis, so one code path serves NoPS, FuPS and anything in
between. With ``K = 1`` the shared network is applied to the whole batch
directly, which is cheaper than a gather and a vmap.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import distrax
import flax.linen as nn
import jax
import jax.numpy as jnp

from marlax.networks.mlp import Actor, Critic
from marlax.sharing.assignment import Assignment

Params = Any
MASKED_LOGIT = -1e9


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


class Policy:
    """Actor-critic with parameter sharing given by an :class:`Assignment`."""

    def __init__(self, config: PolicyConfig, assignment: Assignment):
        self.config = config
        self.assignment = assignment
        self.actor = Actor(config.action_dim, config.actor_hidden, config.activation, config.continuous)
        self.critic = Critic(config.critic_hidden, config.activation)

    @property
    def num_agents(self) -> int:
        return len(self.assignment.groups)

    def init(self, key: jax.Array) -> dict[str, Params]:
        """Fresh parameters ``{"actor": [K, ...], "critic": [K, ...]}``."""
        k = self.assignment.num_sets
        actor_key, critic_key = jax.random.split(key)
        obs = jnp.zeros((self.config.obs_dim,))
        crit = jnp.zeros((self.config.critic_dim,))
        actor = jax.vmap(self.actor.init, in_axes=(0, None))(jax.random.split(actor_key, k), obs)
        critic = jax.vmap(self.critic.init, in_axes=(0, None))(jax.random.split(critic_key, k), crit)
        return {"actor": actor, "critic": critic}

    def _per_agent(self, module: nn.Module, params: Params, x: jax.Array) -> Any:
        """Apply ``module`` with each agent's parameter set; ``x`` is ``[..., N, F]``."""
        if self.assignment.num_sets == 1:
            # One shared set: a plain 2-D matmul over all rows is faster on CPU than a
            # dot_general with several batch dimensions.
            shared = jax.tree_util.tree_map(lambda p: p[0], params)
            out = module.apply(shared, x.reshape(-1, x.shape[-1]))
            return jax.tree_util.tree_map(lambda o: o.reshape(*x.shape[:-1], *o.shape[1:]), out)
        if not self.assignment.is_identity:
            groups = jnp.asarray(self.assignment.groups)
            params = jax.tree_util.tree_map(lambda p: p[groups], params)
        axis = x.ndim - 2
        return jax.vmap(module.apply, in_axes=(0, axis), out_axes=axis)(params, x)

    def action_params(self, actor_params: Params, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        """``obs [..., N, D]`` -> logits or means ``[..., N, A]`` and log-stds ``[..., N, A]``."""
        return self._per_agent(self.actor, actor_params, obs)

    def distribution(
        self, out: jax.Array, log_std: jax.Array, mask: jax.Array | None
    ) -> distrax.Distribution:
        """The action distribution: masked categorical, or diagonal Gaussian."""
        if self.config.continuous:
            return distrax.MultivariateNormalDiag(out, jnp.exp(log_std))
        if mask is not None:
            out = jnp.where(mask, out, MASKED_LOGIT)
        return distrax.Categorical(logits=out)

    def dist(self, actor_params: Params, obs: jax.Array, mask: jax.Array | None) -> distrax.Distribution:
        """Action distribution for ``obs [..., N, D]`` with ``mask [..., N, A]``."""
        out, log_std = self.action_params(actor_params, obs)
        return self.distribution(out, log_std, mask)

    def value(self, critic_params: Params, critic_in: jax.Array) -> jax.Array:
        """``critic_in [..., N, C]`` -> values ``[..., N]``."""
        return self._per_agent(self.critic, critic_params, critic_in)

    def greedy(self, actor_params: Params, obs: jax.Array, mask: jax.Array | None) -> jax.Array:
        """Most likely action: argmax of masked logits, or the Gaussian mean."""
        out, _ = self.action_params(actor_params, obs)
        if self.config.continuous:
            return out
        if mask is not None:
            out = jnp.where(mask, out, MASKED_LOGIT)
        return jnp.argmax(out, axis=-1).astype(jnp.int32)
