import jax
import jax.numpy as jnp
import numpy as np
import pytest

from marlax.envs.core import Discrete, EnvSpec
from marlax.errors import MarlaxError
from marlax.networks.policy import PolicyConfig, mlp_policy
from marlax.sharing import resolve

SPEC = EnvSpec("test", 4, (3,) * 4, (Discrete(2),) * 4, (0, 1, 1, 0), 10, False, 12)


def test_schemes_resolve_to_assignments():
    assert resolve("none", SPEC).groups == (0, 1, 2, 3)
    assert resolve("full", SPEC).groups == (0, 0, 0, 0) and not resolve("full", SPEC).agent_id
    assert resolve("full+id", SPEC).agent_id
    assert resolve("types", SPEC).groups == (0, 1, 1, 0)
    assert resolve([5, 5, 2, 2], SPEC).groups == (0, 0, 1, 1)
    assert resolve("types", SPEC).num_sets == 2


@pytest.mark.parametrize(("scheme", "message"), [("fulll", "did you mean: full"), ([0, 1], "has 2 entries")])
def test_bad_schemes(scheme, message):
    with pytest.raises(MarlaxError, match=message):
        resolve(scheme, SPEC)


@pytest.mark.parametrize("scheme", ["none", "full", "types", [0, 1, 2, 0]])
def test_agents_share_exactly_their_groups_parameters(scheme):
    assignment = resolve(scheme, SPEC)
    policy = mlp_policy(PolicyConfig(3, 2, 3, False, (8,), (8,)), assignment)
    params = policy.init(jax.random.PRNGKey(0))
    assert jax.tree_util.tree_leaves(params["actor"])[0].shape[0] == assignment.num_sets
    obs = jnp.broadcast_to(jnp.arange(3.0), (4, 3))  # the same observation for every agent
    logits, _ = policy.action_params(params["actor"], obs)
    for i in range(4):
        for j in range(4):
            same = assignment.groups[i] == assignment.groups[j]
            assert np.allclose(logits[i], logits[j]) == same

    # Gradients reach only the parameter sets that some agent uses, each from its own agents.
    def loss(actor, agent):
        return policy.action_params(actor, obs)[0][agent].sum()

    grads = jax.grad(loss)(params["actor"], 0)
    kernel = grads["params"]["out"]["kernel"]  # the output layer
    used = np.abs(np.asarray(kernel)).reshape(assignment.num_sets, -1).sum(-1) > 0
    assert used.tolist() == [g == assignment.groups[0] for g in range(assignment.num_sets)]


def test_masked_actions_are_never_chosen():
    policy = mlp_policy(PolicyConfig(3, 4, 3, False, (8,), (8,)), resolve("full", SPEC))
    params = policy.init(jax.random.PRNGKey(0))
    mask = jnp.array([[True, False, False, True]] * 4)
    obs = jnp.ones((4, 3))
    samples = policy.dist(params["actor"], obs, mask).sample(seed=jax.random.PRNGKey(1), sample_shape=(500,))
    assert set(np.unique(samples).tolist()) <= {0, 3}
    assert set(np.asarray(policy.greedy(params["actor"], obs, mask)).tolist()) <= {0, 3}
