"""Selective parameter sharing: pre-training, clustering, the scheme in configs, runs and policies."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from marlax import policy as policies
from marlax.envs.core import make
from marlax.errors import MarlaxError
from marlax.experiment import config as cfg
from marlax.experiment import runner
from marlax.experiment import seps as seps_stage
from marlax.experiment.rundir import RunDir
from marlax.sharing import resolve, seps
from tests.experiment.tiny import tiny

# Enough random-action data for BPS with colours (2, 2): the two groups' encodings lie hundreds of
# posterior stds apart, and the agents of one colour a few.
RECOVER = ["seps.pretrain_steps=8000"]


def config_for(*overrides: str) -> cfg.Config:
    data = {}
    for text in overrides:
        data = cfg.merge(data, cfg.parse_override(text))
    return cfg.from_dict(data)


def test_pretraining_recovers_the_colours_for_every_vmapped_seed():
    config = config_for("env.id=bps-v0", "env.options.groups=[2,2]", "train.seeds=2", *RECOVER)
    env = make(config.env.id, **config.env.options)
    record = seps_stage.stage(config, env, log=lambda _: None)
    assert [r["ari"] for r in record["seeds"]] == [1.0, 1.0]
    assert record["groups"] == [0, 0, 1, 1] and record["k"] == 2 and record["agreeing_seeds"] == 2
    first = record["seeds"][0]
    assert np.asarray(first["encoder_means"]).shape == (4, 10)
    assert set(first["db_scores"]) == {"2", "3"} and first["db_scores"]["2"] < first["db_scores"]["3"]
    assert first["losses"][-1] < first["losses"][0]  # the encoder-decoder learned
    # The seeds differ (their own keys), yet agree.
    assert first["encoder_means"] != record["seeds"][1]["encoder_means"]


def test_cluster_chooses_k_by_davies_bouldin_on_the_encodings():
    # Three groups of two agents: within a group the means differ by a fraction of the posterior std.
    centres = np.array([[4.0, 0.0], [0.0, 4.0], [-4.0, -4.0]])
    means = np.repeat(centres, 2, axis=0) + np.array([[0.01, 0.0], [-0.01, 0.0]] * 3)
    stds = np.full((6, 2), 0.05)
    result = seps.cluster(means, stds)
    assert result.groups == (0, 0, 1, 1, 2, 2) and result.k == 3 and not result.one_group
    assert set(result.db_scores) == {2, 3, 4, 5} and min(result.db_scores.values()) == result.db_scores[3]
    assert seps.cluster(means, stds, k=2).k == 2 and seps.cluster(means, stds, k=2).db_scores == {}
    assert seps.adjusted_rand(result.groups, (7, 7, 8, 8, 9, 9)) == 1.0


@pytest.mark.parametrize(("ratio", "k"), [(1.0, 1), (0.1, 2)])
def test_one_group_rule(ratio, k):
    # Four agents whose means lie at most 0.06 apart with posterior stds of 0.1: their encodings overlap.
    means = np.array([[0.0, 0.0], [0.03, 0.0], [0.02, 0.01], [0.06, 0.0]])
    result = seps.cluster(means, np.full((4, 2), 0.1), one_group_ratio=ratio)
    assert result.k == k and result.one_group == (k == 1)
    if k == 1:
        assert result.groups == (0, 0, 0, 0) and result.spread == pytest.approx(0.06)


def test_small_teams_and_consensus():
    two = np.array([[0.0], [5.0]])
    assert seps.cluster(two, np.full((2, 1), 0.1)).groups == (0, 1)
    assert seps.cluster(two[:1], np.full((1, 1), 0.1)).k == 1
    # Partitions compare after relabelling; ties go to the lowest seed.
    assert seps.consensus([[0, 1, 1], [1, 0, 0], [0, 0, 1]]) == ((0, 1, 1), 0, 2)
    assert seps.consensus([[0, 0, 1], [0, 1, 1]]) == ((0, 0, 1), 0, 1)


def test_options_and_errors():
    config = config_for("sharing.scheme=seps", "seps.k=3", "seps.embedding_dim=5", "seps.data=shared")
    assert (config.seps.k, config.seps.embedding_dim, config.seps.data) == (3, 5, "shared")
    for bad, text in [
        ("seps.k=-1", "seps.k must be >= 0"),
        ("seps.data=all", "seps.data"),
        ("seps.kk=1", "k?"),
    ]:
        with pytest.raises(MarlaxError, match=text):
            config_for(bad)
    env = make("bps-v0", groups=(2, 2))
    with pytest.raises(MarlaxError, match="seps.k is 5 but"):
        seps.check_world(env, seps.SePSConfig(k=5))
    with pytest.raises(MarlaxError, match="pre-training stage"):
        resolve("seps", env.spec)
    with pytest.raises(MarlaxError, match="pre-training stage"):
        policies.from_config(config_for("env.id=bps-v0", "sharing.scheme=seps"))


@settings(max_examples=2, deadline=None, derandomize=True)
@given(st.lists(st.integers(0, 3), min_size=4, max_size=4))
def test_random_partitions_send_each_agents_gradient_to_its_own_set(labels):
    """An explicit partition (``sharing.scheme`` list) trains one step; the loss of agent ``i``
    reaches only parameter set ``groups[i]``, and the step changes every set some agent uses."""
    config = config_for(
        "env.id=bps-v0", "env.options.groups=[2,2]", "network.actor_hidden=[8]", "network.critic_hidden=[8]"
    )
    config = cfg.apply(config, {"sharing": {"scheme": labels}})
    policy, env = policies.from_config(config)
    groups = policy.assignment.groups
    params = policy.init(jax.random.PRNGKey(0))
    obs, state = env.reset(jax.random.PRNGKey(1))
    mask = env.action_mask(state)
    actions = jnp.arange(4) % env.spec.action_dim

    def agent_losses(params):  # [N]: an actor-critic loss of each agent alone
        out = policy.apply(params, obs, mask)
        return -out.dist.log_prob(actions) + out.value**2

    jacobian = jax.jit(jax.jacrev(agent_losses))(params)  # leaves [N, K, ...]
    k = policy.assignment.num_sets
    reached = sum(np.abs(np.asarray(leaf)).reshape(4, k, -1).sum(-1) for leaf in jax.tree.leaves(jacobian))
    assert ((reached > 0) == np.eye(k, dtype=bool)[list(groups)]).all()  # [N, K]: own set, and only it
    tx = optax.adam(1e-2)

    @jax.jit
    def train_step(params):
        grads = jax.grad(lambda p: agent_losses(p).sum())(params)
        updates, _ = tx.update(grads, tx.init(params), params)
        return optax.apply_updates(params, updates)

    new = train_step(params)
    moved = [
        np.abs(np.asarray(a - b)).reshape(a.shape[0], -1).sum(-1) > 0
        for a, b in zip(
            jax.tree_util.tree_leaves(new["actor"]), jax.tree_util.tree_leaves(params["actor"]), strict=True
        )
    ]
    assert np.any(moved, axis=0).all()  # every set some agent uses took the step


def test_a_seps_run_pretrains_once_resumes_and_loads(tmp_path, monkeypatch, capsys):
    config = config_for(
        *tiny("algo.name=a2c", "env.id=bps-v0", "env.options.groups=[2,2]", "sharing.scheme=seps"),
        "train.seeds=2",
        *RECOVER,
    )
    run = RunDir(tmp_path / "run")
    runner.train(config, run, "", progress=False, log=lambda _: None, stop_after_chunks=1)
    record = json.loads((run.path / seps.RESULT).read_text())
    assert record["groups"] == [0, 0, 1, 1] and record["ari"] == 1.0 and len(record["seeds"]) == 2

    def no_second_stage(*args, **kwargs):
        raise AssertionError("the pre-training stage ran again on resume")

    monkeypatch.setattr(seps_stage, "stage", no_second_stage)
    summary = runner.train(config, run, "", progress=False, log=lambda _: None)
    assert summary["finished"] and summary["sharing"] == "seps"
    loaded = policies.load(run.path)
    assert loaded.policy.assignment.groups == (0, 0, 1, 1)
    assert jax.tree_util.tree_leaves(loaded.params["actor"])[0].shape[:2] == (2, 2)  # [seeds, K]
