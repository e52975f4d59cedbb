"""simple_spread-v3: conformance, parity with mpe2 simple_spread_v3, options and views."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import marlax
from marlax.envs.particle.physics import ParticleState
from marlax.errors import MarlaxError
from tests.envs.mpe2_parity import marlax_episodes, marlax_transitions, reference_episodes, worst_errors

simple_spread_v3 = pytest.importorskip("mpe2.simple_spread_v3")

SEEDS = range(12)
STEPS = 25


@pytest.mark.parametrize(
    "options",
    [
        dict(),
        dict(continuous_actions=True),
        dict(N=5, local_ratio=0.3, max_cycles=30),
    ],
    ids=["discrete", "continuous", "n5"],
)
def test_parity_with_mpe2(options):
    """Same states, same actions: equal observations, rewards, states and truncation.

    Checked in float64 (``jax.enable_x64``), where marlax reproduces mpe2's
    float64 arithmetic; what remains is mpe2 rounding its observations to float32.
    """
    ref = simple_spread_v3.parallel_env(**options)
    ep = reference_episodes(ref, SEEDS, STEPS, options.get("continuous_actions", False))
    with jax.enable_x64(True):
        got = marlax_episodes(ep, jnp.float64)
    err = worst_errors(ep, got)
    assert max(err.values()) < 1e-5, err
    np.testing.assert_array_equal(got["truncated"], ep.truncated)
    assert not got["terminated"].any()
    # Contacts happen in these episodes, so the collision penalty is exercised.
    assert (ep.reward < got["reward"].max() - 0.4).any()


def test_transitions_float32():
    """float32 steps from every recorded mpe2 state match mpe2's next observation and reward.

    Whole float32 episodes drift from float64 ones once agents are in deep
    contact (the contact force amplifies rounding ~2x per step), so float32 is
    checked one transition at a time and float64 over whole episodes.
    """
    ref = simple_spread_v3.parallel_env()
    ep = reference_episodes(ref, SEEDS, STEPS, False)
    got = marlax_transitions(ep, jnp.float32)
    np.testing.assert_allclose(got["obs"], ep.obs[:, 1:], atol=1e-5, rtol=0)
    np.testing.assert_allclose(got["reward"], ep.reward, atol=1e-5, rtol=0)


def test_converter_accepts_aec_env_mid_episode():
    from marlax.interop.reference import mpe2_state

    aec = simple_spread_v3.env(N=4, max_cycles=40)
    aec.reset(seed=3)
    for _ in range(2 * 4):  # two full cycles
        aec.step(1)
    env, state = mpe2_state(aec)
    assert env.spec.num_agents == 4 and env.spec.episode_limit == 40
    assert int(state.step) == 2
    world = aec.unwrapped.world
    np.testing.assert_allclose(state.pos[:4], [a.state.p_pos for a in world.agents], atol=1e-6)
    np.testing.assert_allclose(state.vel[:4], [a.state.p_vel for a in world.agents], atol=1e-6)
    obs = env.observe(state)
    for i, name in enumerate(aec.possible_agents):
        np.testing.assert_allclose(obs[i], aec.observe(name), atol=1e-6)


def test_converter_rejects_unmodelled_options():
    from marlax.interop.reference import mpe2_state

    ref = simple_spread_v3.parallel_env(curriculum=True)
    ref.reset(seed=0)
    with pytest.raises(MarlaxError, match="curriculum"):
        mpe2_state(ref)
    ref = simple_spread_v3.parallel_env(num_agent_neighbors=1)
    ref.reset(seed=0)
    with pytest.raises(MarlaxError, match="num_agent_neighbors"):
        mpe2_state(ref)


def test_bad_options():
    with pytest.raises(MarlaxError, match="num_agents"):
        marlax.make("simple_spread-v3", num_agents=0)
    with pytest.raises(MarlaxError, match="local_ratio"):
        marlax.make("simple_spread-v3", local_ratio=1.5)
    with pytest.raises(MarlaxError, match="unknown option"):
        marlax.make("simple_spread-v3", n_agents=3)


def test_spec_views_and_render():
    env = marlax.make("simple_spread-v3", num_agents=4, continuous_actions=True)
    spec = env.spec
    assert spec.obs_sizes == (24,) * 4 and spec.state_dim == 96 and spec.action_dim == 5
    assert not spec.discrete and spec.episode_limit == 25
    _, state = env.reset(jax.random.PRNGKey(1))
    assert state.pos.shape == (8, 2) and state.pos.dtype == jnp.float32
    assert np.all(np.abs(state.pos) <= 1.0) and np.all(state.vel == 0)
    ent = env.entities(state)
    np.testing.assert_array_equal(ent.kind, [0, 0, 0, 0, 1, 1, 1, 1])
    np.testing.assert_array_equal(ent.pos, state.pos)
    np.testing.assert_array_equal(env.global_state(state), env.observe(state).reshape(-1))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    env.render(state, ax)
    assert len(ax.patches) == 8
    plt.close(fig)


def test_reward_rules_on_a_built_state():
    """Two touching agents on two landmarks, the third far from the third landmark."""
    env = marlax.make("simple_spread-v3")
    pos = jnp.asarray([[0.0, 0.0], [0.2, 0.0], [2.0, 0.0], [0.0, 0.0], [0.2, 0.0], [2.0, 1.0]], jnp.float32)
    state = ParticleState(step=jnp.asarray(0), pos=pos, vel=jnp.zeros((6, 2)))
    reward, info = jax.jit(env._reward)(state)
    # global = -(0 + 0 + 1); locals: agents 0 and 1 collide (0.2 < 0.3).
    np.testing.assert_allclose(reward, [-0.5 - 0.5, -0.5 - 0.5, -0.5], atol=1e-6)
    assert float(info["collisions"]) == 1.0 and float(info["occupied_landmarks"]) == 2.0
