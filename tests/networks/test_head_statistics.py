"""The action heads against their definitions.

The rollout sampler (``sampling_noise`` + ``sample_with_noise``) draws from the
policy's distribution: goodness-of-fit tests with a fixed seed, so they are
deterministic, each also checking that it rejects a slightly wrong
distribution, so a sampler that drifts from the policy cannot pass. The
Gaussian head's log-density and entropy equal the closed form.
"""

import jax
import jax.numpy as jnp
import numpy as np
from scipy import stats

from marlax.networks.policy import Policy
from marlax.sharing.assignment import Assignment

DRAWS = 20_000
P_MIN = 1e-3  # a correct sampler fails this with probability 1e-3 per seed; the seed is fixed

# Two agents, six actions; the third agent has a single valid action.
LOGITS = np.array(
    [
        [1.5, -0.5, 0.3, 2.0, -1.0, 0.0],
        [0.0, 0.4, -2.0, 0.2, 1.0, -0.3],
        [3.0, 0.0, 1.0, -1.0, 0.5, 2.0],
    ],
    np.float32,
)
MASK = np.array(
    [
        [True, False, True, True, False, True],
        [True, True, True, True, True, True],
        [False, False, False, False, True, False],
    ]
)


def policy(continuous: bool, action_dim: int, groups: tuple[int, ...] = (0, 0, 0)) -> Policy:
    """A policy of ``len(groups)`` agents; the head methods tested here never read its network."""
    return Policy(None, Assignment(groups), action_dim, continuous)


def masked_softmax(logits: np.ndarray, mask: np.ndarray) -> np.ndarray:
    z = np.where(mask, logits.astype(np.float64), -np.inf)
    e = np.exp(z - z.max(-1, keepdims=True))
    return e / e.sum(-1, keepdims=True)


def chi_square_p(counts: np.ndarray, probs: np.ndarray) -> float:
    """p-value of ``counts`` against ``probs``, over the actions of positive probability."""
    keep = probs > 0
    return float(stats.chisquare(counts[keep], probs[keep] * counts.sum()).pvalue)


def test_categorical_sampler_follows_the_masked_softmax():
    pol = policy(False, LOGITS.shape[-1])
    n, a = LOGITS.shape
    noise = pol.sampling_noise(jax.random.PRNGKey(0), (DRAWS,))
    assert noise.shape == (DRAWS, n, a)
    out = jnp.broadcast_to(jnp.asarray(LOGITS), noise.shape)
    mask = jnp.broadcast_to(jnp.asarray(MASK), noise.shape)
    action, log_prob = jax.jit(pol.sample_with_noise)(out, jnp.zeros_like(out), mask, noise)
    action, log_prob = np.asarray(action), np.asarray(log_prob)
    assert action.shape == log_prob.shape == (DRAWS, n) and action.dtype == np.int32

    probs = masked_softmax(LOGITS, MASK)
    for i in range(n):
        counts = np.bincount(action[:, i], minlength=a)
        assert counts[~MASK[i]].sum() == 0, f"agent {i} drew a masked action: {counts}"
        if MASK[i].sum() > 1:
            assert chi_square_p(counts, probs[i]) > P_MIN, (i, counts, probs[i] * DRAWS)
            # The same counts reject a policy only 10% hotter than the true one.
            hotter = masked_softmax(LOGITS[i] / 1.1, MASK[i])
            assert chi_square_p(counts, hotter) < 1e-6, i
    # The log-probabilities returned with the actions are those of the masked softmax.
    expected = np.log(np.take_along_axis(probs, action.T, axis=1).T)
    np.testing.assert_allclose(log_prob, expected, rtol=1e-5, atol=1e-5)


def test_gaussian_sampler_has_the_policy_mean_and_std():
    pol = policy(True, 4)
    n, a = 3, 4
    mean = np.array([[0.0, 1.5, -2.0, 0.3], [4.0, -0.7, 0.1, 2.2], [-1.0, 0.0, 0.5, -3.0]], np.float32)
    log_std = np.array([[0.0, -1.0, 0.5, -0.3], [0.2, 0.0, -2.0, 1.0], [-0.5, 0.7, 0.0, 0.1]], np.float32)
    noise = pol.sampling_noise(jax.random.PRNGKey(1), (DRAWS,))
    assert noise.shape == (DRAWS, n, a)
    out = jnp.broadcast_to(jnp.asarray(mean), noise.shape)
    ls = jnp.broadcast_to(jnp.asarray(log_std), noise.shape)
    action, log_prob = jax.jit(pol.sample_with_noise)(out, ls, None, noise)
    action = np.asarray(action, np.float64)
    assert action.shape == (DRAWS, n, a) and np.asarray(log_prob).shape == (DRAWS, n)

    std = np.exp(log_std.astype(np.float64))
    se_mean, se_std = std / np.sqrt(DRAWS), std / np.sqrt(2 * DRAWS)
    assert np.all(np.abs(action.mean(0) - mean) < 5 * se_mean), (action.mean(0), mean)
    assert np.all(np.abs(action.std(0) - std) < 5 * se_std), (action.std(0), std)
    # Every coordinate is normal (Kolmogorov-Smirnov) and the coordinates are uncorrelated.
    z = (action - mean) / std
    for i in range(n):
        for j in range(a):
            assert stats.kstest(z[:, i, j], "norm").pvalue > P_MIN, (i, j)
        assert np.all(np.abs(np.corrcoef(z[:, i].T) - np.eye(a)) < 5 / np.sqrt(DRAWS)), i
    # The same test rejects a head whose mean is off by 0.05 std or whose spread is 10% off.
    assert stats.kstest(z[:, 0, 0] - 0.05, "norm").pvalue < 1e-6
    assert stats.kstest(z[:, 0, 0] / 1.1, "norm").pvalue < 1e-6


def test_gaussian_head_matches_the_closed_form():
    """Diagonal Gaussian log-density and entropy, written out in float64 numpy:
    ``log p(a) = -sum((a - mu)^2 / (2 sigma^2) + log sigma) - A/2 log(2 pi)`` and
    ``H = sum(log sigma) + A/2 (1 + log(2 pi))``, whatever the scale of each coordinate."""
    n, a = 3, 4
    pol = policy(True, a, (0, 1, 1))
    rng = np.random.default_rng(5)
    mean = (2.0 * rng.standard_normal((6, n, a))).astype(np.float32)
    log_std = rng.uniform(-2.0, 1.0, (6, n, a)).astype(np.float32)
    action = (mean + np.exp(log_std) * 1.5 * rng.standard_normal((6, n, a))).astype(np.float32)

    mu, ls, x = (v.astype(np.float64) for v in (mean, log_std, action))
    sigma = np.exp(ls)
    log_p = -np.sum((x - mu) ** 2 / (2 * sigma**2) + ls, -1) - 0.5 * a * np.log(2 * np.pi)
    entropy = np.sum(ls, -1) + 0.5 * a * (1 + np.log(2 * np.pi))

    @jax.jit
    def head(mean, log_std, action):
        dist = pol.distribution(mean, log_std, None)
        ours = pol.log_prob_entropy(mean, log_std, None, action)
        return ours, (dist.log_prob(action), dist.entropy()), dist.mean(), dist.stddev()

    ours, theirs, dist_mean, dist_std = head(mean, log_std, action)
    for got in (ours, theirs):
        np.testing.assert_allclose(np.asarray(got[0]), log_p, rtol=1e-5, atol=1e-4)
        np.testing.assert_allclose(np.asarray(got[1]), entropy, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(np.asarray(dist_mean), mu, rtol=1e-6)
    np.testing.assert_allclose(np.asarray(dist_std), sigma, rtol=1e-6)
