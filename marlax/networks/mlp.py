"""Multi-layer perceptron torso and the actor/critic modules built on it."""

from __future__ import annotations

from collections.abc import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

ACTIVATIONS = {"tanh": nn.tanh, "relu": nn.relu}


class MLP(nn.Module):
    """Hidden layers with orthogonal init (gain sqrt 2), as is standard for PPO.

    ``[..., D] -> [..., hidden[-1]]``.
    """

    hidden: Sequence[int] = (64, 64)
    activation: str = "tanh"

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        act = ACTIVATIONS[self.activation]
        for width in self.hidden:
            x = act(nn.Dense(width, kernel_init=nn.initializers.orthogonal(np.sqrt(2)))(x))
        return x


class Actor(nn.Module):
    """Observation ``[..., D]`` and recurrent state ``[..., H]`` to action parameters ``[..., A]``.

    Discrete: logits. Continuous: Gaussian means, plus a state-independent
    ``log_std [A]`` parameter returned alongside. The output layer is scaled by
    0.01 so the initial policy is close to uniform.

    With ``gru > 0`` a GRU cell of that width sits between the MLP and the
    output layer (the recurrent agent of EPyMARL and the MAPPO paper); its state
    ``carry [..., gru]`` is zeroed where ``reset [..., 1]`` is 1 (the first step
    of an episode) before the cell reads it. With ``gru = 0`` the actor is
    feed-forward and ``carry`` (``[..., 0]``) passes through unchanged, so one
    calling convention serves both.
    """

    action_dim: int
    hidden: Sequence[int] = (64, 64)
    activation: str = "tanh"
    continuous: bool = False
    gru: int = 0

    @nn.compact
    def __call__(
        self, x: jax.Array, carry: jax.Array, reset: jax.Array
    ) -> tuple[jax.Array, jax.Array, jax.Array]:
        h = MLP(self.hidden, self.activation)(x)
        if self.gru:
            carry = carry * (1.0 - reset)
            carry, h = nn.GRUCell(self.gru)(carry, h)
        out = nn.Dense(self.action_dim, kernel_init=nn.initializers.orthogonal(0.01))(h)
        log_std = self.param("log_std", nn.initializers.zeros, (self.action_dim,))
        if not self.continuous:
            log_std = jnp.zeros_like(log_std)
        return out, jnp.broadcast_to(log_std, out.shape), carry


class Critic(nn.Module):
    """Critic input ``[..., C]`` to a scalar value ``[...]``."""

    hidden: Sequence[int] = (64, 64)
    activation: str = "tanh"

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        h = MLP(self.hidden, self.activation)(x)
        return nn.Dense(1, kernel_init=nn.initializers.orthogonal(1.0))(h)[..., 0]
