import jax
import jax.numpy as jnp
import numpy as np
import pytest

from marlax.networks.mlp import MLP, dense_dot


def plain(x, w):
    return jax.lax.dot_general(x, w, (((x.ndim - 1,), (0,)), ((), ())))


@pytest.mark.parametrize("shape", [(7, 5), (3, 4, 5)])
def test_dense_dot_has_the_plain_product_and_gradients(shape):
    """Values and both gradients equal ``lax.dot_general``'s, alone and vmapped over a seed axis."""
    kx, kw, kg = jax.random.split(jax.random.PRNGKey(0), 3)
    x = jax.random.normal(kx, (2, *shape))
    w = jax.random.normal(kw, (2, shape[-1], 6))
    g = jax.random.normal(kg, (2, *shape[:-1], 6))

    def loss(dot, x, w, g):
        return jnp.sum(jnp.tanh(dot(x, w, (((x.ndim - 1,), (0,)), ((), ())))) * g)

    fast = jax.vmap(jax.value_and_grad(lambda x, w, g: loss(dense_dot, x, w, g), argnums=(0, 1)))(x, w, g)
    ref = jax.vmap(jax.value_and_grad(lambda x, w, g: loss(jax.lax.dot_general, x, w, g), argnums=(0, 1)))(
        x, w, g
    )
    for a, b in zip(jax.tree_util.tree_leaves(fast), jax.tree_util.tree_leaves(ref), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-5)


def test_mlp_gradients_match_a_plain_dense_mlp():
    """The MLP's parameter gradients are those of the same layers with ``lax.dot_general``."""
    x = jax.random.normal(jax.random.PRNGKey(1), (32, 9))
    mlp = MLP((16, 8))
    params = mlp.init(jax.random.PRNGKey(2), x)

    def reference(params, x):
        for name in ("Dense_0", "Dense_1"):
            layer = params["params"][name]
            x = jnp.tanh(plain(x, layer["kernel"]) + layer["bias"])
        return x

    ours = jax.grad(lambda p: jnp.sum(mlp.apply(p, x) ** 2))(params)
    theirs = jax.grad(lambda p: jnp.sum(reference(p, x) ** 2))(params)
    for a, b in zip(jax.tree_util.tree_leaves(ours), jax.tree_util.tree_leaves(theirs), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-6)
