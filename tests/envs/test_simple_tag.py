"""simple_tag-v3: conformance, parity with mpe2 simple_tag_v3, rewards and padding."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import marlax
from marlax.envs.particle.physics import ParticleState
from marlax.envs.particle.simple_tag import boundary_penalty
from marlax.errors import MarlaxError
from tests.envs.mpe2_parity import marlax_episodes, marlax_transitions, reference_episodes, worst_errors

simple_tag_v3 = pytest.importorskip("mpe2.simple_tag_v3")

SEEDS = range(12)
STEPS = 25


@pytest.mark.parametrize(
    "options",
    [
        dict(),
        dict(continuous_actions=True),
        dict(num_good=2, num_adversaries=4, num_obstacles=3, max_cycles=30),
    ],
    ids=["discrete", "continuous", "2good-4adv-3obst"],
)
def test_parity_with_mpe2(options):
    """Same states, same actions: equal observations (true sizes, zero padding), rewards, states.

    Checked in float64 (``jax.enable_x64``); what remains is mpe2 rounding its
    observations to float32.
    """
    ref = simple_tag_v3.parallel_env(**options)
    ep = reference_episodes(ref, SEEDS, STEPS, options.get("continuous_actions", False))
    with jax.enable_x64(True):
        got = marlax_episodes(ep, jnp.float64)
    err = worst_errors(ep, got)
    assert max(err.values()) < 1e-5, err
    np.testing.assert_array_equal(got["truncated"], ep.truncated)
    assert not got["terminated"].any()
    # The padding of good agents' rows is zero (the reference rows were zero-padded too).
    sizes = ep.env.spec.obs_sizes
    assert np.all(got["obs"][:, :, sizes.index(min(sizes)) :, min(sizes) :] == 0)


def test_transitions_float32():
    """float32 steps from every recorded mpe2 state match mpe2's next observation and reward.

    Whole float32 episodes drift from float64 ones once agents are in deep
    contact (the contact force amplifies rounding ~2x per step), so float32 is
    checked one transition at a time and float64 over whole episodes.
    """
    ref = simple_tag_v3.parallel_env()
    ep = reference_episodes(ref, SEEDS, STEPS, False)
    got = marlax_transitions(ep, jnp.float32)
    np.testing.assert_allclose(got["obs"], ep.obs[:, 1:], atol=1e-5, rtol=0)
    np.testing.assert_allclose(got["reward"], ep.reward, atol=1e-5, rtol=0)


def test_spec():
    env = marlax.make("simple_tag-v3", num_good=2, num_adversaries=2, num_obstacles=1)
    spec = env.spec
    # adversary: 4 + 2 + 2 * 3 + 2 * 2 = 16; good: 14
    assert spec.obs_sizes == (16, 16, 14, 14) and spec.obs_dim == 16
    assert spec.agent_types == (0, 0, 1, 1) and spec.state_dim == 60
    assert not spec.shared_reward
    with pytest.raises(MarlaxError, match="num_good"):
        marlax.make("simple_tag-v3", num_good=0)
    with pytest.raises(MarlaxError, match="num_obstacles"):
        marlax.make("simple_tag-v3", num_obstacles=-1)


def test_rewards_on_a_built_state():
    """Adversaries 0 and 1 touch the good agent, which stands past the boundary."""
    env = marlax.make("simple_tag-v3")
    # The good agent (row 3) is 0.05 from adversaries 0 and 1 (< 0.075 + 0.05) and far from 2.
    pos = jnp.asarray(
        [[0.95, 0.0], [0.95, 0.1], [-0.5, -0.5], [0.95, 0.05], [0.0, 0.5], [0.0, -0.5]], jnp.float32
    )
    state = ParticleState(step=jnp.asarray(0), pos=pos, vel=jnp.zeros((6, 2)))
    reward, info = jax.jit(env._reward)(state)
    penalty = (0.95 - 0.9) * 10  # x = 0.95; y = 0.05 is inside
    np.testing.assert_allclose(reward, [20.0, 20.0, 20.0, -20.0 - penalty], atol=1e-5)
    assert float(info["catches"]) == 2.0
    np.testing.assert_allclose(
        boundary_penalty(jnp.asarray([0.5, 0.9, 0.95, 1.0, 1.5, 3.0])),
        [0.0, 0.0, 0.5, 1.0, np.exp(1.0), 10.0],
        rtol=1e-5,
    )


def test_obstacle_contact_and_speed_cap():
    """An agent overlapping an obstacle is pushed straight out; speeds are capped per role."""
    env = marlax.make("simple_tag-v3", num_adversaries=1, num_good=1, num_obstacles=1)
    pos = jnp.asarray([[-0.2, 0.0], [0.9, 0.9], [0.0, 0.0]], jnp.float32)
    vel = jnp.asarray([[0.0, 0.0], [3.0, 0.0], [0.0, 0.0]], jnp.float32)
    state = ParticleState(step=jnp.asarray(0), pos=pos, vel=vel)
    _, state, *_ = jax.jit(env.step)(jax.random.PRNGKey(0), state, jnp.asarray([0, 0]))
    # Overlap 0.275 - 0.2 = 0.075 (deep: softplus is linear) -> force 7.5 outward -> dv = 0.75.
    np.testing.assert_allclose(state.vel[0], [-0.75, 0.0], atol=1e-5)
    np.testing.assert_allclose(state.pos[0], pos[0], atol=1e-7)  # position moved by the old velocity
    # Good agent: 3 * 0.75 = 2.25 exceeds 1.3 and is rescaled, keeping its direction.
    np.testing.assert_allclose(state.vel[1], [1.3, 0.0], atol=1e-6)
    np.testing.assert_allclose(state.pos[2], [0.0, 0.0])  # obstacles never move
