"""The particle physics core against mpe2's World, on worlds with every kind of entity."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from marlax.envs.particle import physics
from tests.reference_packages import require

core = require("mpe2._mpe_utils.core")

# Four agents and three landmarks with mixed sizes, colliders, accelerations and speed caps.
SIZE = [0.05, 0.15, 0.1, 0.075, 0.2, 0.05, 0.1]
COLLIDE = [True, True, False, True, True, False, True]
ACCEL = [3.0, 4.0, None, 2.0]
MAX_SPEED = [1.0, None, 1.3, 0.5]
MOVES = np.asarray([[0, 0], [-1, 0], [1, 0], [0, -1], [0, 1]], np.float64)
COUNT = 64


def bodies() -> physics.Bodies:
    return physics.Bodies.make(
        size=SIZE,
        movable=[True] * 4 + [False] * 3,
        collide=COLLIDE,
        accel=[physics.DEFAULT_SENSITIVITY if a is None else a for a in ACCEL] + [5.0] * 3,
        max_speed=[np.inf if s is None else s for s in MAX_SPEED] + [np.inf] * 3,
    )


def mpe2_step(pos, vel, moves):
    """One mpe2 World.step from the given state; the agents' forces set as SimpleEnv sets them."""
    world = core.World()
    world.agents = [core.Agent() for _ in range(4)]
    world.landmarks = [core.Landmark() for _ in range(3)]
    for i, e in enumerate(world.entities):
        e.size, e.collide = SIZE[i], COLLIDE[i]
        e.state.p_pos, e.state.p_vel = pos[i].copy(), vel[i].copy()
    for i, agent in enumerate(world.agents):
        agent.silent = True
        agent.accel, agent.max_speed = ACCEL[i], MAX_SPEED[i]
        agent.action.u = MOVES[moves[i]] * (5.0 if ACCEL[i] is None else ACCEL[i])
    for landmark in world.landmarks:
        landmark.movable = False
    world.step()
    return (
        np.stack([e.state.p_pos for e in world.entities]),
        np.stack([e.state.p_vel for e in world.entities]),
    )


def random_cases():
    rng = np.random.default_rng(7)
    pos = rng.uniform(-0.3, 0.3, (COUNT, 7, 2))  # crowded: most cases have contacts
    vel = rng.normal(0.0, 1.0, (COUNT, 7, 2))
    vel[:, 4:] = 0.0
    moves = rng.integers(0, 5, (COUNT, 4))
    return pos, vel, moves


@pytest.mark.parametrize("unroll", [physics.UNROLL_MAX_PAIRS, 0], ids=["unrolled-sums", "segment-sums"])
def test_step_matches_mpe2_world(unroll, monkeypatch):
    monkeypatch.setattr(physics, "UNROLL_MAX_PAIRS", unroll)
    pos, vel, moves = random_cases()
    expected = [mpe2_step(pos[c], vel[c], moves[c]) for c in range(COUNT)]
    b = bodies()
    with jax.enable_x64(True):
        step = jax.jit(jax.vmap(lambda p, v, a: physics.physics_step(b, p, v, a, False)))
        got_pos, got_vel = step(jnp.asarray(pos), jnp.asarray(vel), jnp.asarray(moves))
    np.testing.assert_allclose(got_pos, np.stack([e[0] for e in expected]), atol=1e-12, rtol=0)
    np.testing.assert_allclose(got_vel, np.stack([e[1] for e in expected]), atol=1e-12, rtol=0)
    # The cases exercise contacts and speed caps.
    speed = np.linalg.norm(np.asarray(got_vel)[:, :4], axis=-1)
    assert np.isclose(speed[:, 0], 1.0).any() and np.isclose(speed[:, 3], 0.5).any()
    free = np.asarray(vel)[:, :4] * 0.75 + MOVES[moves] * np.asarray([3.0, 4.0, 5.0, 2.0])[:, None] * 0.1
    assert (np.abs(np.asarray(got_vel)[:, [1]] - free[:, [1]]) > 1e-3).any()  # agent 1 was pushed


def test_contact_pairs_and_continuous_actions():
    b = bodies()
    pairs = b.contact_pairs
    # Colliders 0, 1, 3 (agents) and 4, 6 (landmarks); landmark-landmark pairs never count.
    expected = [(0, 1), (0, 3), (0, 4), (0, 6), (1, 3), (1, 4), (1, 6), (3, 4), (3, 6)]
    assert list(zip(pairs.a.tolist(), pairs.b.tolist(), strict=True)) == expected
    a = jnp.asarray([[0.9, 0.2, 0.7, 0.1, 0.6], [0.0, 1.5, -0.5, 0.3, 0.3], [0, 0, 0, 0, 0], [1, 1, 1, 1, 1]])
    fx, fy = physics.action_force(b, a, continuous=True)
    # Clipped to [0, 1]; x = a2 - a1, y = a4 - a3, scaled by each agent's accel.
    np.testing.assert_allclose(fx, [3.0 * 0.5, 4.0 * -1.0, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(fy, [3.0 * 0.5, 0.0, 0.0, 0.0], atol=1e-6)


def test_off_diagonal():
    x = jnp.arange(16.0).reshape(4, 4)
    expected = np.asarray(x)[~np.eye(4, dtype=bool)].reshape(4, 3)
    np.testing.assert_array_equal(physics.off_diagonal(x), expected)
    assert physics.off_diagonal(jnp.ones((1, 1, 2))).shape == (1, 0, 2)


def test_movable_entities_come_first():
    with pytest.raises(ValueError, match="first"):
        physics.Bodies.make(size=[0.1, 0.1], movable=[False, True], collide=[True, True])
