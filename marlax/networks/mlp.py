"""Multi-layer perceptron torso and the actor/critic modules built on it."""

from __future__ import annotations

from collections.abc import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

from marlax import backend

ACTIVATIONS = {"tanh": nn.tanh, "relu": nn.relu}


@jax.custom_vjp
def _matmul(x: jax.Array, w: jax.Array) -> jax.Array:
    """``x [..., I] @ w [I, O]``, differentiated by :func:`_matmul_bwd`."""
    return x @ w


def _matmul_fwd(x: jax.Array, w: jax.Array):
    return x @ w, (x, w)


def _matmul_bwd(res, g: jax.Array):
    # The weight gradient contracts the rows: x^T g. Written as it comes, XLA:CPU runs that
    # product, whose left operand is transposed, on its generic dot; contracting a materialised
    # [I, rows] copy instead (kept from being folded back by the barrier) takes the fast YNNPACK
    # path. IPPO's update (1536-row minibatches, 64-wide layers): 12% faster for one seed, 19% for
    # five vmapped seeds.
    x, w = res
    rows = x.reshape(-1, x.shape[-1])
    x_t = jax.lax.optimization_barrier(rows.T)  # [I, rows]
    return g @ w.T, x_t @ g.reshape(-1, g.shape[-1])


_matmul.defvjp(_matmul_fwd, _matmul_bwd)


def dense_dot(lhs, rhs, dimension_numbers, precision=None, preferred_element_type=None):
    """``lax.dot_general`` for ``nn.Dense`` (``[..., I] x [I, O]``) with a weight gradient that
    XLA:CPU computes on its fast matrix-product path (:func:`_matmul_bwd`).

    The trick is used on the CPU backend only (:func:`marlax.backend.on_cpu`, read at trace
    time): it targets XLA:CPU's choice of matrix-product kernel and was measured faster there
    alone, while on other backends the materialised transpose is an extra copy that no
    measurement pays for, so they, like other contractions, get plain ``lax.dot_general``.
    Both paths give the same values and gradients up to float rounding (tested).
    """
    (lhs_contract, rhs_contract), batch = dimension_numbers
    if (
        rhs.ndim == 2
        and tuple(lhs_contract) == (lhs.ndim - 1,)
        and tuple(rhs_contract) == (0,)
        and batch == ((), ())
        and precision is None
        and preferred_element_type is None
        and backend.on_cpu()
    ):
        return _matmul(lhs, rhs)
    return jax.lax.dot_general(lhs, rhs, dimension_numbers, precision, preferred_element_type)


def Dense(features: int, **kwargs) -> nn.Dense:  # noqa: N802 (a layer constructor)
    """``nn.Dense`` with :func:`dense_dot` (its CPU weight-gradient trick on the CPU backend only)."""
    return nn.Dense(features, dot_general=dense_dot, **kwargs)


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
            x = act(Dense(width, kernel_init=nn.initializers.orthogonal(np.sqrt(2)))(x))
        return x


def _orthogonal_blocks(blocks: int):
    """Initialiser of a ``[H, blocks * H]`` kernel: ``blocks`` independent orthogonal ``[H, H]`` blocks."""

    def init(key: jax.Array, shape: tuple[int, ...], dtype=jnp.float32) -> jax.Array:
        width = shape[1] // blocks
        keys = jax.random.split(key, blocks)
        return jnp.concatenate(
            [nn.initializers.orthogonal()(k, (shape[0], width), dtype) for k in keys], axis=-1
        )

    return init


class Actor(nn.Module):
    """Observation ``[..., D]`` and recurrent state ``[..., H]`` to action parameters ``[..., A]``.

    Discrete: logits. Continuous: Gaussian means, plus a state-independent
    ``log_std [A]`` parameter returned alongside. The output layer is scaled by
    0.01 so the initial policy is close to uniform.

    With ``gru > 0`` a GRU of that width sits between the MLP and the output
    layer (the recurrent agent of EPyMARL and the MAPPO paper); its state
    ``carry [..., gru]`` is zeroed where ``reset [..., 1]`` is 1 (the first step
    of an episode) before the cell reads it. With ``gru = 0`` the actor is
    feed-forward and ``carry`` (``[..., 0]``) passes through unchanged, so one
    calling convention serves both.

    The GRU (gates reset r, update z, candidate n; the formulation of PyTorch,
    cuDNN and flax's ``GRUCell``)::

        r = sigmoid(W_r x + U_r h + b_r)      z = sigmoid(W_z x + U_z h + b_z)
        n = tanh(W_n x + b_n + r * (U_n h + c_n))      h' = (1 - z) * n + z * h

    is written here rather than taken from ``flax.linen.GRUCell`` because that
    cell applies six small matrix products inside every step. Here the input
    products ``W x + b`` are one ``[F, 3H]`` product (:meth:`encode`), which a
    replay of a rollout ``[T, B]`` computes for every step at once, and the
    recurrence (:meth:`recur`) is one ``[H, 3H]`` product per step; the
    output layer (:meth:`head`) again runs on all steps at once.
    """

    action_dim: int
    hidden: Sequence[int] = (64, 64)
    activation: str = "tanh"
    continuous: bool = False
    gru: int = 0

    def setup(self) -> None:
        self.torso = MLP(self.hidden, self.activation)
        if self.gru:
            self.gru_input = Dense(3 * self.gru, name="gru_input")  # W and b of the three gates
            self.gru_hidden = Dense(
                3 * self.gru, use_bias=False, kernel_init=_orthogonal_blocks(3), name="gru_hidden"
            )  # U
            self.gru_candidate_bias = self.param("gru_candidate_bias", nn.initializers.zeros, (self.gru,))
        self.out = Dense(self.action_dim, kernel_init=nn.initializers.orthogonal(0.01))
        self.log_std = self.param("log_std", nn.initializers.zeros, (self.action_dim,))

    def encode(self, x: jax.Array) -> jax.Array:
        """``x [..., D]`` -> the GRU's input products ``[..., 3H]`` (the MLP features when feed-forward)."""
        h = self.torso(x)
        return self.gru_input(h) if self.gru else h

    def recur(self, carry: jax.Array, encoded: jax.Array, reset: jax.Array) -> jax.Array:
        """GRU step: ``carry [..., H]``, ``encode``'s ``[..., 3H]``, ``reset [..., 1]`` -> ``[..., H]``."""
        if not self.gru:
            return carry
        carry = carry * (1.0 - reset)
        x_r, x_z, x_n = jnp.split(encoded, 3, axis=-1)
        h_r, h_z, h_n = jnp.split(self.gru_hidden(carry), 3, axis=-1)
        r = nn.sigmoid(x_r + h_r)
        z = nn.sigmoid(x_z + h_z)
        n = jnp.tanh(x_n + r * (h_n + self.gru_candidate_bias))
        return (1.0 - z) * n + z * carry

    def head(self, h: jax.Array) -> tuple[jax.Array, jax.Array]:
        """Features ``[..., F]`` (the GRU state, or ``encode``'s output when feed-forward) ->
        logits or means and log-stds ``[..., A]``."""
        out = self.out(h)
        log_std = self.log_std if self.continuous else jnp.zeros_like(self.log_std)
        return out, jnp.broadcast_to(log_std, out.shape)

    def __call__(
        self, x: jax.Array, carry: jax.Array, reset: jax.Array
    ) -> tuple[jax.Array, jax.Array, jax.Array]:
        encoded = self.encode(x)
        if not self.gru:
            return (*self.head(encoded), carry)
        carry = self.recur(carry, encoded, reset)
        return (*self.head(carry), carry)


class Critic(nn.Module):
    """Critic input ``[..., C]`` to a scalar value ``[...]``."""

    hidden: Sequence[int] = (64, 64)
    activation: str = "tanh"

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        h = MLP(self.hidden, self.activation)(x)
        return Dense(1, kernel_init=nn.initializers.orthogonal(1.0))(h)[..., 0]
