"""The graph network kinds (gnn, egnn, e2gn2) and the grid worlds' cell embedding (tile-mlp)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import marlax
import marlax.policy
from marlax.errors import MarlaxError
from marlax.experiment import runner
from marlax.experiment.rundir import METRICS, RunDir
from marlax.registry import NETWORKS
from tests.experiment.tiny import tiny

QUIET = dict(progress=False, log=lambda _: None)
SMALL = {"gnn": dict(hidden=8), "egnn": dict(hidden=8), "e2gn2": dict(hidden=8), "tile-mlp": {}}


def outputs(policy):
    """Compiled ``(params, obs, entities, mask, state) -> (logits [N, A], values [N])``."""

    def run(params, obs, entities=None, mask=None, state=None):
        out = policy.apply(params, obs, mask, entities, state=state)
        return out.logits, out.value

    return jax.jit(run)


def rotation(angle: float) -> jax.Array:
    c, s = np.cos(angle), np.sin(angle)
    return jnp.asarray([[c, -s], [s, c]], jnp.float32)


def scene(env, seed: int):
    """A simple_spread state with random velocities, its observation and its entities."""
    obs, state = env.reset(jax.random.PRNGKey(seed))
    state = state.replace(vel=0.5 * jax.random.normal(jax.random.PRNGKey(seed + 100), state.vel.shape))
    return obs, env.entities(state)


def moved(entities, rot: jax.Array, shift: jax.Array):
    return entities.replace(pos=entities.pos @ rot.T + shift, vel=entities.vel @ rot.T)


@pytest.mark.parametrize(
    "kind, options",
    [("egnn", {}), ("e2gn2", {}), ("e2gn2", {"radius": 1.0, "layers": 3}), ("egnn", {"neighbours": 2})],
)
def test_rotating_and_translating_the_scene_rotates_movement_and_keeps_invariants(kind, options):
    env = marlax.make("simple_spread-v3")
    policy = marlax.policy.make(env, network=kind, sharing="none", hidden=16, **options)
    params = policy.init(jax.random.PRNGKey(0))
    apply, features = outputs(policy), jax.jit(policy.network.features)
    obs, entities = scene(env, 1)
    logits, value = apply(params, obs, entities)
    _, vector = features(params["actor"], obs, entities)
    for angle, shift in [(0.7, (0.3, -2.0)), (np.pi / 2, (1.5, 0.25))]:
        rot = rotation(angle)
        turned = moved(entities, rot, jnp.asarray(shift))
        turned_logits, turned_value = apply(params, obs, turned)
        _, turned_vector = features(params["actor"], obs, turned)
        np.testing.assert_allclose(turned_vector, vector @ rot.T, atol=1e-5)
        np.testing.assert_allclose(turned_value, value, atol=1e-5)  # invariant outputs
        np.testing.assert_allclose(turned_logits[:, 0], logits[:, 0], atol=1e-5)  # no-op
    # A quarter turn counter-clockwise: left <- up, right <- down, down <- left, up <- right.
    np.testing.assert_allclose(turned_logits[:, 1:], logits[:, [4, 3, 1, 2]], atol=1e-5)
    assert np.abs(np.asarray(logits[:, 1:])).max() > 1e-3  # the movement logits are not all zero


def mirrored(params):
    """An initialisation as likely as ``params`` (the initialisers are symmetric under a sign flip
    of a last layer) with the first layer's phi_u and phi_x and every phi_v negated: for E2GN2
    that negates u^1 and then, by induction, every later u^l."""

    def flip(path, leaf):
        names = [str(getattr(k, "key", "")) for k in path]
        negate = any(n in ("phi_u_0", "phi_x_0") or n.startswith("phi_v") for n in names)
        return -leaf if negate and "Dense_1" in names else leaf

    return jax.tree_util.tree_map_with_path(flip, params)


def test_e2gn2_starts_unbiased_where_egnn_points_along_the_position():
    """Over random initialisations, EGNN's movement vector is on average the agent's position
    (from the centroid): every agent is pushed outwards. E2GN2's averages to zero: each
    initialisation has an equally likely mirror image whose vector is exactly the opposite."""
    env = marlax.make("simple_spread-v3")
    obs, entities = scene(env, 0)
    pos = np.asarray(entities.pos)
    centred = pos[:3] - pos.mean(0)  # the agents, from the centroid of every entity
    for kind, inits in [("egnn", 8), ("e2gn2", 64)]:
        keys = jax.random.split(jax.random.PRNGKey(7), inits)
        policy = marlax.policy.make(env, network=kind, sharing="full", hidden=8)
        # One initialisation after another (lax.map, one compiled program): a vmapped orthogonal
        # initialiser's batched QR can hang XLA:CPU (docs/architecture.md).
        params = jax.jit(lambda ks, policy=policy: jax.lax.map(policy.init, ks))(keys)

        def vector(p, policy=policy):
            return policy.network.features(p["actor"], obs, entities)[1]

        out = np.asarray(jax.jit(jax.vmap(vector))(params))  # [inits, N, 2]
        mean, rms = out.mean(0), np.sqrt((out**2).sum(-1).mean(0))  # [N, 2], [N]
        first = jax.tree_util.tree_map(lambda x: x[0], params)
        mirror = np.asarray(vector(mirrored(first)))
        if kind == "egnn":
            cos = (mean * centred).sum(-1) / np.linalg.norm(mean, axis=-1) / np.linalg.norm(centred, axis=-1)
            assert np.all(cos > 0.95), cos
            np.testing.assert_allclose(
                np.linalg.norm(mean, axis=-1), np.linalg.norm(centred, axis=-1), rtol=0.1
            )
            assert not np.allclose(mirror, -out[0], atol=1e-3)
        else:
            # 64 draws of a zero-mean vector: the mean is about rms / 8.
            assert np.all(np.linalg.norm(mean, axis=-1) < 0.35 * rms), (mean, rms)
            np.testing.assert_allclose(mirror, -out[0], atol=1e-6)


def test_gnn_mixes_agents_and_its_radius_cuts_distant_entities():
    env = marlax.make("simple_spread-v3")
    obs, entities = scene(env, 3)
    pos = jnp.asarray([[0.0, 0.0], [0.3, 0.0], [0.6, 0.0], [0.1, 0.1], [5.0, 5.0], [-0.2, 0.3]])
    near = entities.replace(pos=pos)
    far_moved = entities.replace(pos=pos.at[4].set([-4.0, 6.0]))  # still > 1 from everything
    agent_moved = entities.replace(pos=pos.at[2].set([0.5, 0.2]))
    for radius, cut in [(0.0, False), (1.0, True)]:
        policy = marlax.policy.make(env, network="gnn", hidden=16, radius=radius, observation_features=False)
        params, apply = policy.init(jax.random.PRNGKey(0)), outputs(policy)
        logits = apply(params, obs, near)[0]
        assert np.array_equal(logits, apply(params, obs, far_moved)[0]) == cut
        assert not np.allclose(logits[0], apply(params, obs, agent_moved)[0][0])


@pytest.mark.parametrize("kind", ["gnn", "egnn", "e2gn2"])
@pytest.mark.parametrize("radius", [0.0, 0.8])
def test_the_k_nearest_graph_is_the_dense_graph_when_k_covers_every_entity(kind, radius):
    """Six entities: k = 5 (every other entity) and k = 9 (more slots than entities) give the
    all-pairs outputs to float rounding, with or without a radius; k = 2 gives others."""
    env = marlax.make("simple_spread-v3")
    obs, entities = scene(env, 4)
    logits, values = {}, {}
    for k in (0, 2, 5, 9):
        policy = marlax.policy.make(env, network=kind, hidden=16, radius=radius, neighbours=k)
        params = policy.init(jax.random.PRNGKey(0))  # the same parameters whatever k
        logits[k], values[k] = outputs(policy)(params, obs, entities)
    for k in (5, 9):
        np.testing.assert_allclose(logits[k], logits[0], atol=1e-5)
        np.testing.assert_allclose(values[k], values[0], atol=1e-5)
    assert not np.allclose(logits[2], logits[0], atol=1e-3)


def test_the_k_nearest_senders_are_the_nearest_within_the_radius():
    from marlax.networks.graph import nearest

    env = marlax.make("simple_spread-v3")
    _, entities = scene(env, 0)
    pos = jnp.asarray([[0.0, 0.0], [0.5, 0.0], [0.0, 0.2], [3.0, 0.0], [0.0, -0.9], [2.9, 0.1]])
    index, weights = nearest(entities.replace(pos=pos), 1.0, 2)
    assert index[0].tolist() == [2, 1] and np.allclose(weights[0], 0.5)
    assert index[3].tolist()[0] == 5 and np.allclose(weights[3], [1.0, 0.0])  # one neighbour in range
    absent = entities.replace(pos=pos, present=entities.present.at[2].set(False))
    index, weights = nearest(absent, 0.0, 2)
    assert 2 not in index[0].tolist() and np.all(weights[2] == 0)  # an absent entity hears nothing


def test_tile_embedding_reads_codes_as_categories():
    """Swapping two rows of the tile-type table is the same as swapping those codes in the
    observation: the codes are looked up, not read as numbers."""
    env = marlax.make("coverage-v0")
    policy = marlax.policy.make(env, network="tile-mlp", actor_hidden=(16,), critic_hidden=(16,))
    params, apply = policy.init(jax.random.PRNGKey(0)), outputs(policy)
    obs, _ = env.reset(jax.random.PRNGKey(0))
    cells = env.height * env.width
    table = params["actor"]["params"]["cell_embedding"]["tile"]["embedding"]  # [K, codes, d]
    swapped = jax.tree_util.tree_map(lambda x: x, params)
    swapped["actor"]["params"]["cell_embedding"]["tile"]["embedding"] = table[
        :, [0, 1, 2, 3, 4, 5, 7, 6, 8, 9]
    ]
    codes = obs[:, :cells]
    flipped = jnp.where(codes == 6, 7.0, jnp.where(codes == 7, 6.0, codes))
    assert not np.array_equal(codes, flipped)
    a = apply(params, obs)[0]
    np.testing.assert_allclose(apply(swapped, obs.at[:, :cells].set(flipped))[0], a, atol=1e-6)
    assert not np.allclose(a, apply(params, obs.at[:, :cells].set(flipped))[0])


@pytest.mark.parametrize(
    "kind, env_id",
    [
        ("gnn", "simple_spread-v3"),
        ("gnn", "coverage-v0"),
        ("egnn", "simple_spread-v3"),
        ("e2gn2", "simple_spread-v3"),
        ("tile-mlp", "coverage-v0"),
    ],
)
def test_every_kind_builds_with_both_critics_and_any_sharing(kind, env_id):
    env = marlax.make(env_id)
    obs, state = env.reset(jax.random.PRNGKey(0))
    n, a = env.spec.num_agents, env.spec.action_dim
    for critic, sharing in [("independent", "none"), ("centralised", "full+id")]:
        policy = marlax.policy.make(env, network=kind, sharing=sharing, critic=critic, **SMALL[kind])
        params = policy.init(jax.random.PRNGKey(1))
        entities = env.entities(state) if policy.needs_entities else None
        logits, value = outputs(policy)(
            params, obs, entities, env.action_mask(state), env.global_state(state)
        )
        assert logits.shape == (n, a) and value.shape == (n,)
        assert np.all(np.isfinite(logits)) and np.all(np.isfinite(value))


def test_bad_combinations_are_one_line_errors():
    with pytest.raises(MarlaxError, match="network.kind=egnn .* needs a particle world"):
        marlax.policy.make("coverage-v0", network="egnn")
    with pytest.raises(MarlaxError, match="network.kind=tile-mlp .*coverage-v0"):
        marlax.policy.make("simple_spread-v3", network="tile-mlp")
    with pytest.raises(MarlaxError, match="network.radius must be >= 0"):
        marlax.policy.make("simple_spread-v3", network="gnn", radius=-1.0)
    assert {"gnn", "egnn", "e2gn2", "tile-mlp"} <= set(NETWORKS.entries())


# Each kind trains once, learners and critics alternating over the kinds (a graph program compiles
# slowly; every pair passed when run, and the networks' outputs do not depend on the learner).
TRAIN = [
    ("gnn", "ppo", "independent"),
    ("egnn", "a2c", "centralised"),
    ("e2gn2", "ppo", "centralised"),
    ("tile-mlp", "a2c", "independent"),
]


@pytest.mark.parametrize("kind, algo, critic", TRAIN, ids=["-".join(t) for t in TRAIN])
def test_every_kind_trains_with_every_learner(tmp_path, kind, algo, critic):
    learner = [o for o in tiny(f"algo.name={algo}", f"algo.critic={critic}") if not o.startswith("network.")]
    if kind == "tile-mlp":
        world = [
            "env.id=coverage-v0",
            "env.options.max_steps=20",
            "network.actor_hidden=[16]",
            "network.critic_hidden=[16]",
        ]
    else:
        world = ["network.hidden=8", "network.layers=1"]
    config, preset = runner.resolve(None, [*learner, f"network.kind={kind}", *world], seeds=1)
    summary = runner.train(config, RunDir(tmp_path / "run"), preset, **QUIET)
    assert summary["finished"] and summary["network"] == kind
    rows = RunDir(tmp_path / "run").read_rows(METRICS)
    assert len(rows) == config.num_updates
    assert all(np.isfinite(float(r[m])) for r in rows for m in ("policy_loss", "value_loss", "entropy"))
    assert np.isfinite(summary["eval_return_mean"])
