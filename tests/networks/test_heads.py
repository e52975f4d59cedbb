"""The learner's log-probabilities and entropies equal those of the distrax distributions."""

import jax
import numpy as np
import pytest

from marlax.networks.policy import PolicyConfig, mlp_policy
from marlax.sharing.assignment import Assignment

N, D, A = 3, 5, 4


@pytest.mark.parametrize("continuous", [False, True], ids=["categorical", "gaussian"])
def test_log_prob_entropy_matches_distribution(continuous):
    pol = mlp_policy(PolicyConfig(D, A, D, continuous, (16,), (16,)), Assignment((0, 1, 1)))
    keys = jax.random.split(jax.random.PRNGKey(0), 4)
    out = 3.0 * jax.random.normal(keys[0], (6, N, A))
    log_std = 0.3 * jax.random.normal(keys[1], (6, N, A))
    mask = None if continuous else jax.random.uniform(keys[2], (6, N, A)) < 0.6
    if mask is not None:
        mask = mask.at[..., 0].set(True)  # every agent keeps a valid action
    dist = pol.distribution(out, log_std, mask)
    action = dist.sample(seed=keys[3])
    log_prob, entropy = pol.log_prob_entropy(out, log_std, mask, action)
    assert log_prob.shape == entropy.shape == (6, N)
    np.testing.assert_allclose(log_prob, dist.log_prob(action), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(entropy, dist.entropy(), rtol=1e-5, atol=1e-5)
    if mask is not None:  # masked actions carry no probability: at most log(valid actions) of entropy
        assert np.all(np.asarray(entropy) <= np.log(np.asarray(mask).sum(-1)) + 1e-5)
