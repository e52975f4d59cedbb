"""Array helpers for the football world that lower to XLA:CPU's fast fused loops.

A batched step of ``football-v0`` is a few hundred small kernels over ``[B, P, ...]`` arrays, so
how each idea lowers decides its speed: XLA:CPU hands every dot to a library kernel and runs
``jnp.argmax``'s paired (value, index) reduction as a scalar loop, where plain multiplies, adds,
maxima and minima fuse with their neighbours and vectorise (on academy 3 vs 1 at batch 4096 the
two took about half of a step). Each helper returns what its ``jnp`` counterpart does on finite
inputs.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def planar_inner(v: jax.Array, w: jax.Array) -> jax.Array:
    """``[...]`` inner products of ``v [..., 2]`` and ``w [..., 2]`` (broadcast), pair by pair."""
    return v[..., 0] * w[..., 0] + v[..., 1] * w[..., 1]


def planar_dot(v: jax.Array, w: jax.Array) -> jax.Array:
    """``v [..., 2]`` times ``w [K, 2]`` (or one ``[2]`` vector) over the last axis: ``[..., K]`` (``[...]``).

    Multiplies and adds rather than ``@``: a library call costs far more than a contraction over
    two numbers.
    """
    return planar_inner(v if w.ndim == 1 else v[..., None, :], w)


def planar_norm2(v: jax.Array) -> jax.Array:
    """``[...]`` squared length of ``v [..., 2]``."""
    return planar_inner(v, v)


def planar_norm(v: jax.Array) -> jax.Array:
    """``[...]`` length of ``v [..., 2]`` (``jnp.linalg.norm(v, axis=-1)``; a reduction over a
    trailing axis of two lowers to a slow loop)."""
    return jnp.sqrt(planar_norm2(v))


def pick(x: jax.Array, i: jax.Array) -> jax.Array:
    """``x[i]`` for a traced index ``i`` into the leading axis of ``x [P, ...]``, as a masked sum:
    under ``vmap`` a gather is a loop of its own, the masked sum fuses with what feeds it."""
    x = jnp.asarray(x)
    hit = jnp.arange(x.shape[0]) == i
    hit = hit.reshape(hit.shape + (1,) * (x.ndim - 1))
    if x.dtype == jnp.bool_:
        return jnp.any(hit & x, axis=0)
    return jnp.sum(jnp.where(hit, x, jnp.zeros((), x.dtype)), axis=0)


def uniform16(key: jax.Array, count: int) -> jax.Array:
    """``[count]`` float32 uniform numbers in ``(0, 1)`` on a grid of ``2**-16``, two from each 32
    random bits: the world's chances (a hesitation, a tackle, a shot's error) need no finer grid,
    and half the bits halve the step's random-number cost, a fifth of an academy step."""
    bits = jax.random.bits(key, ((count + 1) // 2,), jnp.uint32)
    halves = jnp.concatenate([bits >> 16, bits & 0xFFFF])[:count]
    return (halves.astype(jnp.float32) + 0.5) * (1.0 / 65536.0)


def _first_index(x: jax.Array, extreme: jax.Array, axis: int) -> jax.Array:
    """The first index along ``axis`` where ``x`` equals ``extreme`` (its max or min, kept dims)."""
    iota = jax.lax.broadcasted_iota(jnp.int32, x.shape, axis % x.ndim)
    return jnp.min(jnp.where(x == extreme, iota, x.shape[axis]), axis=axis)


def argmax(x: jax.Array, axis: int = -1) -> jax.Array:
    """``jnp.argmax(x, axis)`` (the first maximum's index, int32) as a max and a min reduction."""
    return _first_index(x, jnp.max(x, axis=axis, keepdims=True), axis)


def argmin(x: jax.Array, axis: int = -1) -> jax.Array:
    """``jnp.argmin(x, axis)`` (the first minimum's index, int32) as two min reductions."""
    return _first_index(x, jnp.min(x, axis=axis, keepdims=True), axis)
