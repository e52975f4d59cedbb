"""``dense_dot``: the CPU weight-gradient trick and the plain product it falls back to elsewhere agree."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from marlax import backend
from marlax.networks.mlp import MLP, dense_dot


def dims(x):
    """The contraction of ``nn.Dense``: ``[..., I] x [I, O]``."""
    return (((x.ndim - 1,), (0,)), ((), ()))


def plain(x, w):
    return jax.lax.dot_general(x, w, dims(x))


@pytest.fixture(params=[True, False], ids=["cpu_trick", "plain"])
def cpu(request, monkeypatch):
    """Run the test with ``on_cpu`` forced either way, whatever the backend really is."""
    monkeypatch.setattr(backend, "on_cpu", lambda: request.param)
    return request.param


def loss(dot, x, w, g):
    return jnp.sum(jnp.tanh(dot(x, w, dims(x))) * g)


def operands(shape):
    """``x [2, ..., 5]``, ``w [2, 5, 6]`` and an output cotangent ``g``: a leading seed axis of 2."""
    rng = np.random.default_rng(0)
    x = rng.standard_normal((2, *shape)).astype(np.float32)
    w = rng.standard_normal((2, shape[-1], 6)).astype(np.float32)
    g = rng.standard_normal((2, *shape[:-1], 6)).astype(np.float32)
    return x, w, g


def values_and_grads(dot, x, w, g):
    """Loss and both gradients, vmapped over a leading seed axis (one compiled program)."""
    return jax.jit(jax.vmap(jax.value_and_grad(lambda x, w, g: loss(dot, x, w, g), argnums=(0, 1))))(x, w, g)


@pytest.mark.parametrize("shape", [(7, 5), (3, 4, 5)])
def test_dense_dot_has_the_plain_product_and_gradients(shape, cpu):
    """Values and both gradients equal ``lax.dot_general``'s, alone and vmapped over a seed axis."""
    x, w, g = operands(shape)
    ours = values_and_grads(dense_dot, x, w, g)
    ref = values_and_grads(jax.lax.dot_general, x, w, g)
    for a, b in zip(jax.tree_util.tree_leaves(ours), jax.tree_util.tree_leaves(ref), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("shape", [(7, 5), (3, 4, 5)])
def test_cpu_trick_and_plain_path_agree(shape, monkeypatch):
    """The two branches of ``dense_dot`` side by side: same values, same gradients."""
    x, w, g = operands(shape)
    results = {}
    for on_cpu in (True, False):
        monkeypatch.setattr(backend, "on_cpu", lambda on_cpu=on_cpu: on_cpu)
        results[on_cpu] = values_and_grads(dense_dot, x, w, g)
    trick, fallback = (jax.tree_util.tree_leaves(results[k]) for k in (True, False))
    for a, b in zip(trick, fallback, strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-5)


def test_the_trick_is_taken_on_cpu_only(cpu):
    """The trick (a ``custom_vjp`` whose weight gradient reads a transposed copy behind an
    ``optimization_barrier``) is in the traced program exactly when ``on_cpu`` says so, and only for
    the ``nn.Dense`` contraction; other contractions always get ``lax.dot_general``."""
    x, w, g = operands((7, 5))
    forward = str(jax.make_jaxpr(lambda x, w: dense_dot(x, w, dims(x)))(x[0], w[0]))
    assert ("custom_vjp" in forward) == cpu
    grad = str(jax.make_jaxpr(jax.grad(lambda x, w: loss(dense_dot, x, w, g[0]), argnums=1))(x[0], w[0]))
    assert ("optimization_barrier" in grad) == cpu
    batched = (((2,), (1,)), ((0,), (0,)))  # a product with a batch axis: never the trick
    assert "custom_vjp" not in str(jax.make_jaxpr(lambda x, w: dense_dot(x, w, batched))(x, w))
    np.testing.assert_allclose(
        np.asarray(dense_dot(x, w, batched)), np.asarray(jax.lax.dot_general(x, w, batched)), rtol=1e-6
    )


def test_mlp_gradients_match_a_plain_dense_mlp(cpu):
    """The MLP's parameter gradients are those of the same layers with ``lax.dot_general``."""
    rng = np.random.default_rng(1)
    x = rng.standard_normal((32, 9)).astype(np.float32)
    mlp = MLP((16, 8))
    shapes = jax.eval_shape(mlp.init, jax.random.PRNGKey(2), x)  # random values: no initialiser to compile
    params = jax.tree_util.tree_map(lambda s: rng.standard_normal(s.shape).astype(np.float32), shapes)

    def reference(params, x):
        for name in ("Dense_0", "Dense_1"):
            layer = params["params"][name]
            x = jnp.tanh(plain(x, layer["kernel"]) + layer["bias"])
        return x

    ours = jax.jit(jax.grad(lambda p: jnp.sum(mlp.apply(p, x) ** 2)))(params)
    theirs = jax.jit(jax.grad(lambda p: jnp.sum(reference(p, x) ** 2)))(params)
    for a, b in zip(jax.tree_util.tree_leaves(ours), jax.tree_util.tree_leaves(theirs), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-6)
