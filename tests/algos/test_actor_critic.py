import jax
import jax.numpy as jnp
import numpy as np
import pytest

from marlax.algos.actor_critic import ActorCriticState, Batch, ValueNorm
from marlax.experiment.runner import compile_learner, resolve
from tests.experiment.tiny import tiny


def trainer(*overrides):
    """A one-seed learner: its functions are called as they are, not over a seed axis."""
    lam = [] if "algo.name=a2c" in overrides else ["algo.gae_lambda=1.0"]
    config, _ = resolve(None, tiny("algo.gamma=0.5", *lam, *overrides), seeds=1)
    return compile_learner(config).learner


def fake_batch(t, e, n, reward, terminated, truncated, value, final_value):
    shape = (t, e, n)
    zeros = jnp.zeros(shape)
    return Batch(
        obs=zeros[..., None],
        critic_in=final_value[..., None] * 0,
        mask=zeros[..., None] > 0,
        action=zeros.astype(jnp.int32),
        log_prob=zeros,
        value=value,
        reward=reward,
        terminated=terminated,
        truncated=truncated,
        final_critic_in=final_value[..., None],
        episode_return=zeros[..., 0],
        episode_end=terminated,
        first=terminated,
        carry=zeros[..., :0],
    )


def test_advantages_bootstrap_on_truncation_not_termination(monkeypatch):
    tr = trainer()
    # The critic "network" reads its value straight from the input's last feature.
    monkeypatch.setattr(tr.policy, "value", lambda params, x, entities=None: x[..., -1])
    monkeypatch.setattr(tr.vec, "global_state", lambda state: jnp.zeros((1, 1)))
    value = jnp.full((2, 1, 1), 10.0)
    final_value = jnp.full((2, 1, 1), 4.0)
    reward = jnp.ones((2, 1, 1))
    last_obs = jnp.full((1, 1, 1), 8.0)
    runner = ActorCriticState(None, None, None, last_obs, ValueNorm.create(), None, None, None, None)
    runner = runner.replace(params={"critic": None})
    for term, trunc, expected_target in [
        ((True, False), (False, False), 1.0),  # step 0 terminates: no bootstrap
        ((False, False), (True, False), 1.0 + 0.5 * 4.0),  # step 0 truncated: bootstrap from V(final obs)
        (
            (False, False),
            (False, False),
            1.0 + 0.5 * (1.0 + 0.5 * 8.0),
        ),  # no ending: 2-step return to V(last)
    ]:
        batch = fake_batch(
            2, 1, 1, reward, jnp.array(term)[:, None], jnp.array(trunc)[:, None], value, final_value
        )
        adv, target = tr.advantages(runner, batch)
        assert float(target[0, 0, 0]) == pytest.approx(expected_target)
        assert float(adv[0, 0, 0]) == pytest.approx(expected_target - 10.0)


@pytest.mark.parametrize(
    "overrides",
    [
        [],
        ["algo.name=a2c"],
        ["algo.critic=centralised", "algo.normalize_values=true"],
        ["sharing.scheme=none"],
        ["sharing.scheme=full+id"],
        ["env.options.continuous_actions=true"],
        ["env.id=simple_tag-v3", "sharing.scheme=types", "algo.critic=centralised"],
    ],
)
def test_every_variant_updates_and_stays_finite(overrides):
    tr = trainer(*overrides)
    state = jax.jit(tr.init)(jax.random.PRNGKey(0))
    new, metrics = jax.jit(tr.update)(state)
    for key in ("policy_loss", "value_loss", "entropy", "grad_norm"):
        assert np.isfinite(float(metrics[key])), key
    moved = jax.tree_util.tree_map(lambda a, b: bool(jnp.any(a != b)), state.params, new.params)
    assert all(jax.tree_util.tree_leaves(moved["critic"]))
    # The actor learns too: every layer of it moves (the Gaussian log-std only where it is used).
    actor = moved["actor"]["params"]
    assert all(all(jax.tree_util.tree_leaves(layer)) for name, layer in actor.items() if name != "log_std")
    assert actor["log_std"] == ("env.options.continuous_actions=true" in overrides)
    assert int(new.update) == 1


@pytest.mark.parametrize("bptt", [True, False], ids=["through_time", "stored_state"])
def test_recurrent_learner_replays_the_behaviour_policy(bptt):
    """With a negligible learning rate every gradient step sees the rollout's own log-probabilities again:
    the replay through time, or one step from the state the rollout stored, must recompute them."""
    tr = trainer("algo.lr=1e-12", "network.actor_gru=8", f"network.gru_bptt={str(bptt).lower()}")
    state = jax.jit(tr.init)(jax.random.PRNGKey(0))
    # A sharp policy (the output layer starts near zero), so that a wrong replay shows in the ratio.
    out = state.params["actor"]["params"]["out"]
    sharp = {**out, "kernel": out["kernel"] * 300.0}
    actor = {"params": {**state.params["actor"]["params"], "out": sharp}}
    state = state.replace(params={**state.params, "actor": actor})
    state, _ = jax.jit(tr.update)(state)  # a second update starts from a non-zero recurrent state
    assert float(jnp.abs(state.carry).max()) > 0
    _, metrics = jax.jit(tr.update)(state)
    assert abs(float(metrics["approx_kl"])) < 1e-6
    assert np.isfinite(float(metrics["policy_loss"]))


def test_random_permutation_is_a_uniform_shuffle():
    from marlax.algos.actor_critic import random_permutation

    for n in (1, 5, 2048, 3000):
        perm = np.asarray(random_permutation(jax.random.PRNGKey(n), n))
        assert perm.dtype == np.int32 and sorted(perm.tolist()) == list(range(n))
    # Where each of 8 indices lands over 4000 shuffles: binomial(4000, 1/8), 500 +- 21 (5 sigma: +-105).
    perms = np.asarray(
        jax.vmap(lambda k: random_permutation(k, 8))(jax.random.split(jax.random.PRNGKey(0), 4000))
    )
    counts = np.stack([(perms == i).sum(0) for i in range(8)])  # [index, position]
    assert counts.min() > 395 and counts.max() < 605, counts
    assert not np.array_equal(perms[0], perms[1])
