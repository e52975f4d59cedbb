"""The recurrent actor: one step at a time equals the replay of a whole rollout, and resets cut memory."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from marlax.networks.policy import PolicyConfig, mlp_policy
from marlax.sharing.assignment import Assignment

N, D, A, H = 3, 5, 4, 8


def policy(groups):
    return mlp_policy(PolicyConfig(D, A, D, False, (16,), (16,), "tanh", actor_gru=H), Assignment(groups))


@pytest.mark.parametrize("groups", [(0, 0, 0), (0, 1, 2), (0, 1, 1)], ids=["full", "none", "groups"])
def test_sequence_replay_equals_stepping(groups):
    pol = policy(groups)
    params = pol.init(jax.random.PRNGKey(0))["actor"]
    t, b = 7, 2
    obs = jax.random.normal(jax.random.PRNGKey(1), (t, b, N, D))
    first = jnp.zeros((t, b), bool).at[0].set(True).at[4, 1].set(True)  # env 1 starts an episode at t=4
    carry = jax.random.normal(jax.random.PRNGKey(2), (b, N, H))
    replayed = pol.sequence_dist(params, obs, None, carry, first).logits  # [T, B, N, A]
    stepped, c = [], carry
    for i in range(t):
        out, _, c = pol.step(params, obs[i], c, first[i])
        stepped.append(jax.nn.log_softmax(out))  # distrax keeps normalised logits
    np.testing.assert_allclose(np.asarray(replayed), np.stack(stepped), rtol=1e-5, atol=1e-6)


def test_memory_changes_actions_and_first_step_forgets_it():
    pol = policy((0, 0, 0))
    params = pol.init(jax.random.PRNGKey(0))["actor"]
    obs = jax.random.normal(jax.random.PRNGKey(1), (N, D))
    a, b = jax.random.normal(jax.random.PRNGKey(2), (2, N, H))
    out_a, _, next_a = pol.step(params, obs, a, jnp.array(False))
    out_b, _, next_b = pol.step(params, obs, b, jnp.array(False))
    assert not np.allclose(out_a, out_b)  # the state is read
    reset_a = pol.step(params, obs, a, jnp.array(True))
    reset_b = pol.step(params, obs, b, jnp.array(True))
    for x, y in zip(reset_a, reset_b, strict=True):  # a first step ignores what came before
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    fresh = pol.step(params, obs, pol.initial_carry(), jnp.array(False))
    np.testing.assert_allclose(np.asarray(reset_a[0]), np.asarray(fresh[0]), rtol=1e-6)
    assert next_a.shape == (N, H) and not np.allclose(next_a, a)


def test_feedforward_actor_carries_no_state():
    pol = mlp_policy(PolicyConfig(D, A, D, False, (16,), (16,)), Assignment((0, 0, 0)))
    params = pol.init(jax.random.PRNGKey(0))["actor"]
    obs = jax.random.normal(jax.random.PRNGKey(1), (2, N, D))
    out, _, carry = pol.step(params, obs, pol.initial_carry((2,)), jnp.zeros((2,), bool))
    assert carry.shape == (2, N, 0)
    np.testing.assert_allclose(np.asarray(out), np.asarray(pol.action_params(params, obs)[0]), rtol=1e-6)
