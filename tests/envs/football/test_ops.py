"""The football world's lowering helpers (``football/ops.py``) against their ``jnp`` counterparts,
and the built-in AI's carrier, reasoned from its own view, against the plain all-pairs rule."""

import jax
import jax.numpy as jnp
import numpy as np

import marlax
from marlax.envs.football import constants as C
from marlax.envs.football import ops, scripted


def test_argmax_and_argmin_pick_the_first_extreme_as_jnp_does():
    rng = np.random.default_rng(0)
    x = rng.integers(0, 4, size=(64, 7)).astype(np.float32)  # many ties
    for axis in (0, 1, -1):
        np.testing.assert_array_equal(ops.argmax(jnp.asarray(x), axis), np.argmax(x, axis))
        np.testing.assert_array_equal(ops.argmin(jnp.asarray(x), axis), np.argmin(x, axis))
    flags = jnp.asarray([False, True, False, True])
    assert int(ops.argmax(flags)) == 1


def test_planar_products_and_norms_equal_the_dense_ones():
    rng = np.random.default_rng(1)
    v = rng.normal(size=(5, 6, 2)).astype(np.float32)
    w = rng.normal(size=(8, 2)).astype(np.float32)
    np.testing.assert_allclose(ops.planar_dot(v, w), v @ w.T, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(ops.planar_dot(v, w[0]), v @ w[0], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(ops.planar_inner(v, v[:1]), np.sum(v * v[:1], -1), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(ops.planar_norm(v), np.linalg.norm(v, axis=-1), rtol=1e-6)


def test_pick_equals_indexing():
    x = jnp.arange(12.0).reshape(6, 2)
    flags = jnp.asarray([True, False, True])
    for i in range(6):
        np.testing.assert_array_equal(ops.pick(x, jnp.asarray(i)), x[i])
        np.testing.assert_array_equal(ops.pick(jnp.arange(6), jnp.asarray(i)), i)
    assert bool(ops.pick(flags, jnp.asarray(2))) and not bool(ops.pick(flags, jnp.asarray(1)))


def test_uniform16_is_uniform_on_the_open_interval():
    u = np.asarray(jax.vmap(lambda k: ops.uniform16(k, 7))(jax.random.split(jax.random.PRNGKey(0), 20000)))
    assert u.shape == (20000, 7) and u.min() > 0.0 and u.max() < 1.0
    np.testing.assert_allclose(u.mean(axis=0), 0.5, atol=0.01)
    np.testing.assert_allclose((u < 0.1).mean(axis=0), 0.1, atol=0.01)
    assert np.all(np.abs(np.corrcoef(u.T) - np.eye(7)) < 0.03)  # the two halves of a draw are independent


def plain_dribble_bearing(state, teams, carrier: int) -> int:
    """The dribble direction (1..8, own frame) of the plain rule: every player's value over the 8
    bearings from the all-pairs ``[P, P, 8]`` danger, read at the carrier."""
    sign = np.asarray(teams.sign, np.float32)[:, None]
    team = np.asarray(teams.team)
    world = np.asarray(state.pos, np.float32)
    pos = world * sign
    gap = np.linalg.norm(world[:, None] - world[None], axis=-1)
    rel = (world[None] - world[:, None]) * sign[:, :, None]
    rel_u = rel / np.maximum(gap, 1e-9)[..., None]
    dirs = np.asarray(C.DIRECTIONS[1:], np.float32)
    opp = team[:, None] != team[None, :]
    danger = np.where(opp, np.clip(0.15 - gap, 0.0, None) / 0.15 * 2.0, 0.0)
    to_goal = np.asarray([1.0, 0.0]) - pos
    goal_u = to_goal / np.maximum(np.linalg.norm(to_goal, axis=-1), 1e-9)[:, None]
    value = goal_u @ dirs.T - np.sum(danger[..., None] * np.maximum(rel_u @ dirs.T, 0.0), axis=1)
    value = value - 2.0 * (np.abs(pos[:, None, 1] + dirs[None, :, 1] * 0.06) > 0.38)
    return 1 + int(np.argmax(value[carrier]))


def test_carrier_dribbles_the_way_the_all_pairs_rule_says():
    env = marlax.make("football-v0", scenario="academy_3_vs_1_with_keeper", difficulty=1.0)
    teams, start = env.teams, env.start_state()
    script = jax.jit(lambda state, noise: scripted.script_actions(None, state, teams, noise=noise))
    rng = np.random.default_rng(2)
    checked = 0
    for _ in range(60):
        carrier = int(rng.integers(1, teams.num_players))  # any outfield player of either team
        pos = rng.uniform([-0.9, -0.38], [0.9, 0.38], size=(teams.num_players, 2)).astype(np.float32)
        pos[carrier] = rng.uniform([-0.6, -0.3], [0.6, 0.3])  # out of shooting range
        state = start.replace(pos=jnp.asarray(pos), owner=jnp.asarray(carrier, jnp.int32))
        state = state.replace(ball_pos=jnp.concatenate([state.pos[carrier], jnp.zeros(1)]))
        noise = jnp.full((3, teams.num_players), 0.99)  # no hesitation, no sprint or slide rolls
        action = int(script(state, noise)[carrier])
        bearing = plain_dribble_bearing(state, teams, carrier)
        if team_is_right := teams.team[carrier] == 1:
            bearing = int(C.MIRRORED_DIRECTION[bearing])
        if C.LEFT <= action <= C.BOTTOM_LEFT:  # the carrier dribbles (it did not pass)
            assert action == bearing, (carrier, team_is_right, action, bearing)
            checked += 1
    assert checked >= 30
