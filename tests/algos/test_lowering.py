"""Lowering tricks taken on XLA:CPU only, against the plain versions other backends use.

``random_permutation`` (one sort of 32-bit words) stands in for
``jax.random.permutation``; programs that run once per run compile with
``RUN_ONCE_COMPILER_OPTIONS``. Each trick must keep the plain version's
contract: the same kind of permutation, the same values.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from marlax import backend

P_MIN = 1e-3  # fixed seeds: a correct shuffle fails with probability 1e-3, once and for all
DRAWS = 24_000


def ours(key: jax.Array, n: int) -> jax.Array:
    from marlax.algos.actor_critic import random_permutation

    return random_permutation(key, n)


def plain(key: jax.Array, n: int) -> jax.Array:
    return jax.random.permutation(key, n)


def few_bits(key: jax.Array, n: int) -> jax.Array:
    """A broken shuffle: a stable sort by 2 random bits, so tied indices keep their order."""
    return jnp.argsort(jax.random.randint(key, (n,), 0, 4), stable=True).astype(jnp.int32)


SHUFFLES = {"random_permutation": ours, "jax.random.permutation": plain}


def draws(shuffle, n: int, count: int = DRAWS, seed: int = 0) -> np.ndarray:
    keys = jax.random.split(jax.random.PRNGKey(seed), count)
    return np.asarray(jax.jit(jax.vmap(lambda k: shuffle(k, n)))(keys))


def permutation_p(perms: np.ndarray) -> float:
    """Chi-square p-value of the counts of each of the ``n!`` orders against equal frequencies."""
    n = perms.shape[1]
    code = np.zeros(len(perms), np.int64)  # the order as a number in base n (distinct for permutations)
    for j in range(n):
        code = code * n + perms[:, j]
    _, counts = np.unique(code, return_counts=True)
    orders = int(np.prod(np.arange(1, n + 1)))
    counts = np.concatenate([counts, np.zeros(orders - len(counts), np.int64)])  # orders never drawn
    return float(stats.chisquare(counts).pvalue)


def position_p(perms: np.ndarray) -> float:
    """Chi-square p-value of where each index lands (an ``n x n`` table of counts, each ``1/n``)."""
    n = perms.shape[1]
    table = np.stack([(perms == i).sum(0) for i in range(n)])  # [index, position]
    # Every row and column sums to the number of draws: (n - 1)^2 degrees of freedom.
    chi2 = ((table - len(perms) / n) ** 2 / (len(perms) / n)).sum()
    return float(stats.chi2.sf(chi2, (n - 1) ** 2))


@pytest.mark.parametrize("name", list(SHUFFLES))
def test_shuffle_is_a_permutation(name):
    shuffle = SHUFFLES[name]
    for n in (1, 2, 5, 64, 1000, 2048, 3000):
        perm = np.asarray(jax.jit(shuffle, static_argnums=1)(jax.random.PRNGKey(n), n))
        assert perm.shape == (n,) and perm.dtype == np.int32, (n, perm.dtype)
        np.testing.assert_array_equal(np.sort(perm), np.arange(n))
    batch = draws(shuffle, 16, count=8)  # vmapped, as the learner's minibatches use it
    assert all(sorted(p) == list(range(16)) for p in batch.tolist())
    assert len({tuple(p) for p in batch.tolist()}) == 8


@pytest.mark.parametrize("name", list(SHUFFLES))
def test_shuffle_is_uniform(name):
    """All 24 orders of 4 indices equally often, and each of 7 indices at each position equally often."""
    shuffle = SHUFFLES[name]
    assert permutation_p(draws(shuffle, 4)) > P_MIN
    assert position_p(draws(shuffle, 7, seed=1)) > P_MIN


def test_uniformity_tests_reject_a_biased_shuffle():
    """The same tests see the bias of too few random bits (ties keep their order)."""
    assert permutation_p(draws(few_bits, 4)) < 1e-6
    assert position_p(draws(few_bits, 7, seed=1)) < 1e-6


def test_run_once_compiler_options_keep_the_values():
    """A run-once program (orthogonal initialisers, a world's reset) gives the same values whether
    compiled with ``RUN_ONCE_COMPILER_OPTIONS`` or with XLA's defaults."""
    if not backend.on_cpu():
        pytest.skip("the run-once compiler options are XLA:CPU's")
    import flax.linen as nn

    from marlax.envs.grid.lbf import LevelBasedForaging
    from marlax.experiment.runner import RUN_ONCE_COMPILER_OPTIONS

    env = LevelBasedForaging(size=5, num_agents=2, num_food=2)

    def program(key):
        k1, k2, k3 = jax.random.split(key, 3)
        kernel = nn.initializers.orthogonal(np.sqrt(2))(k1, (3, 12, 12))  # batched QR
        _, state = jax.vmap(env.reset)(jax.random.split(k2, 4))
        features = jnp.tanh(jax.random.normal(k3, (8, 12)) @ kernel[0])  # float arithmetic on them
        return kernel, state, features

    key = jax.random.PRNGKey(0)
    default = jax.jit(program)(key)
    run_once = jax.jit(program, compiler_options=RUN_ONCE_COMPILER_OPTIONS)(key)
    for a, b in zip(jax.tree_util.tree_leaves(default), jax.tree_util.tree_leaves(run_once), strict=True):
        a, b = np.asarray(a), np.asarray(b)
        assert a.dtype == b.dtype and a.shape == b.shape
        if np.issubdtype(a.dtype, np.floating):
            np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)
        else:
            np.testing.assert_array_equal(a, b)
