"""The fused GRU of ``Actor`` is flax's ``GRUCell`` with its weights laid out differently."""

import jax
import jax.numpy as jnp
import numpy as np
from flax import linen as nn

from marlax.networks.mlp import Actor

D, A, H = 5, 4, 8
KEY = jax.random.PRNGKey(0)


def random_like(shapes, seed: int):
    """Normal arrays (std 0.5, numpy's: nothing to compile) with the structure and shapes of ``shapes``."""
    rng = np.random.default_rng(seed)
    return jax.tree_util.tree_map(lambda x: (0.5 * rng.standard_normal(x.shape)).astype(np.float32), shapes)


def test_fused_gru_equals_flax_gru_cell():
    """``Actor.encode`` + ``Actor.recur`` compute flax's ``GRUCell`` on the MLP features, given the
    cell's weights in the fused layout: ``gru_input = [ir | iz | in]`` (kernels and biases),
    ``gru_hidden = [hr | hz | hn]`` (kernels) and ``gru_candidate_bias = hn``'s bias."""
    b, t, hidden = 4, 6, 16
    actor = Actor(A, (hidden,), gru=H)
    cell = nn.GRUCell(H)
    # Random values in both layouts (shapes from eval_shape: no initialiser runs); random biases
    # make every bias's place in the layout count.
    params = random_like(jax.eval_shape(actor.init, KEY, jnp.zeros((D,)), jnp.zeros((H,)), jnp.ones((1,))), 0)
    cell_params = random_like(jax.eval_shape(cell.init, KEY, jnp.zeros((H,)), jnp.zeros((hidden,))), 1)
    cell_params = cell_params["params"]
    assert set(cell_params) == {"ir", "iz", "in", "hr", "hz", "hn"}
    assert all("bias" not in cell_params[g] for g in ("hr", "hz"))  # the input layers carry those biases
    fused = dict(params["params"])
    fused["gru_input"] = {
        "kernel": np.concatenate([cell_params[g]["kernel"] for g in ("ir", "iz", "in")], axis=-1),
        "bias": np.concatenate([cell_params[g]["bias"] for g in ("ir", "iz", "in")]),
    }
    fused["gru_hidden"] = {
        "kernel": np.concatenate([cell_params[g]["kernel"] for g in ("hr", "hz", "hn")], axis=-1)
    }
    fused["gru_candidate_bias"] = cell_params["hn"]["bias"]
    fused = {"params": fused}

    rng = np.random.default_rng(3)
    obs = rng.standard_normal((t, b, D)).astype(np.float32)
    reset = np.zeros((t, b, 1), np.float32)
    reset[0], reset[3, 1] = 1.0, 1.0  # row 1 opens an episode at step 3
    start = rng.standard_normal((b, H)).astype(np.float32)

    @jax.jit
    def run(start, obs, reset):
        """States ``[T, B, H]``: ours by ``encode`` + ``recur``, ours by ``__call__``, flax's cell."""
        ours = called = theirs = start
        states = []
        for i in range(t):
            features = actor.apply(fused, obs[i], method=lambda m, x: m.torso(x))
            theirs = cell.apply({"params": cell_params}, theirs * (1.0 - reset[i]), features)[0]
            encoded = actor.apply(fused, obs[i], method=Actor.encode)
            ours = actor.apply(fused, ours, encoded, reset[i], method=Actor.recur)
            called = actor.apply(fused, obs[i], called, reset[i])[2]
            states.append((ours, called, theirs))
        return jax.tree_util.tree_map(lambda *x: jnp.stack(x), *states)

    ours, called, theirs = (np.asarray(x) for x in run(start, obs, reset))
    np.testing.assert_allclose(ours, theirs, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(called, ours, rtol=1e-6, atol=1e-6)
    assert np.abs(ours).max() > 0.1  # the state is not trivially small
