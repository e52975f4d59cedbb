"""simple_spread-v3/-v4: parity with mpe2 1.2.0's simple_spread_v4, the episode-end rules, options and views.

mpe2 1.2.0 ships only ``simple_spread_v4``. Without ``terminate_on_success``
v3 and v4 are the same scenario, so the v3 world is checked against it
directly; with it they differ only when success comes on the last cycle
(v3: truncated, v4: terminated), which ``test_success_rule_v3_v4`` checks
transition by transition.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import marlax
from marlax.envs.particle.physics import ParticleState
from marlax.errors import MarlaxError
from marlax.interop.reference import mpe2_state
from tests.envs.mpe2_parity import check_episodes as parity_episodes
from tests.envs.mpe2_parity import (
    marlax_transitions,
    reference_episodes,
    write_state,
)
from tests.reference_packages import require

simple_spread_v4 = require("mpe2.simple_spread_v4")

SEEDS = range(12)
STEPS = 25


def check_episodes(options, version, seeds):
    """Whole float64 episodes: equal observations, rewards, states and episode ends."""
    return parity_episodes(
        simple_spread_v4.parallel_env(**options), "simple_spread", options, version, seeds, STEPS
    )


@pytest.mark.parametrize(
    "options",
    [
        dict(),
        dict(continuous_actions=True),
        dict(N=5, local_ratio=0.3, max_cycles=30),
    ],
    ids=["discrete", "continuous", "n5"],
)
def test_v3_parity_with_mpe2(options):
    """Same states, same actions: equal observations, rewards, states and truncation.

    Checked in float64 (``jax.enable_x64``), where marlax reproduces mpe2's
    float64 arithmetic; what remains is mpe2 rounding its observations to float32.
    """
    ep, got = check_episodes(options, 3, SEEDS)
    assert not got["terminated"].any()
    # Contacts happen in these episodes, so the collision penalty is exercised.
    assert (ep.reward < got["reward"].max() - 0.4).any()


@pytest.mark.parametrize(
    "options",
    [
        dict(),
        dict(radius=0.8),
        dict(N=4, num_agent_neighbors=2, num_landmark_neighbors=5),
        dict(N=4, radius=1.0, num_agent_neighbors=2, num_landmark_neighbors=3, knn_mode="masked"),
        dict(N=1, radius=1.0, terminate_on_success=True, continuous_actions=True),
    ],
    ids=["full", "radius", "caps-compact", "radius-caps-masked", "n1-radius-success"],
)
def test_v4_parity_with_mpe2(options):
    """simple_spread-v4 with mpe2 1.2.0's partial-observability options, whole float64 episodes."""
    ep, got = check_episodes(options, 4, range(6))
    if "radius" in options or "num_agent_neighbors" in options:
        first = ep.obs[:, 1:][ep.valid]  # some slots are hidden (zero) and some seen in these episodes
        assert (first[..., 4:] == 0).any() and (first[..., 4:] != 0).any()


@pytest.mark.parametrize(
    ("options", "version"),
    [(dict(), 3), (dict(N=4, radius=0.9, num_agent_neighbors=2, num_landmark_neighbors=2), 4)],
    ids=["v3", "v4-radius-caps"],
)
def test_transitions_float32(options, version):
    """float32 steps from every recorded mpe2 state match mpe2's next observation and reward.

    Whole float32 episodes drift from float64 ones once agents are in deep
    contact (the contact force amplifies rounding ~2x per step), so float32 is
    checked one transition at a time and float64 over whole episodes.
    """
    ref = simple_spread_v4.parallel_env(**options)
    ep = reference_episodes(ref, SEEDS, STEPS, False, version=version)
    got = marlax_transitions(ep, jnp.float32)
    np.testing.assert_allclose(got["obs"], ep.obs[:, 1:], atol=1e-5, rtol=0)
    np.testing.assert_allclose(got["reward"], ep.reward, atol=1e-5, rtol=0)


LANDMARKS = [[-0.6, 0.0], [0.0, 0.6], [0.6, 0.0]]
# (agent positions, agent velocities, every landmark covered after the move)
SUCCESS_CASES = [
    ([[-0.55, 0.0], [0.0, 0.65], [0.6, 0.05]], [[0.0, 0.0]] * 3, True),
    # agent 0 starts 0.12 from its landmark and moves 0.05 closer: success is judged after the move
    ([[-0.72, 0.0], [0.0, 0.65], [0.6, 0.05]], [[0.5, 0.0], [0.0, 0.0], [0.0, 0.0]], True),
    ([[-0.3, 0.0], [0.0, 0.65], [0.6, 0.05]], [[0.0, 0.0]] * 3, False),
]


def test_success_rule_v3_v4():
    """From identical states and actions: v4 ends as mpe2 1.2.0; v3 differs exactly on a last-cycle success.

    ``max_cycles = 5``; each state is stepped after 0, 3 and 4 steps (the last
    is the last cycle). A success there is terminated in mpe2 1.2.0 and
    simple_spread-v4, and truncated in simple_spread-v3 (the time limit came
    first in mpe2's v3); observations, rewards and all other episode ends agree.
    """
    ref = simple_spread_v4.parallel_env(terminate_on_success=True, max_cycles=5)
    names = ref.possible_agents
    cases, states, expected = [], [], []
    for agents, agent_vel, success in SUCCESS_CASES:
        for steps in (0, 3, 4):
            ref.reset(seed=0)
            pos = np.asarray(agents + LANDMARKS, np.float64)
            vel = np.concatenate([np.asarray(agent_vel, np.float64), np.zeros((3, 2))])
            write_state(ref, pos, vel, steps)
            env4, state = mpe2_state(ref)
            states.append(state)
            obs, reward, term, trunc, _ = ref.step({name: 0 for name in names})
            expected.append(([obs[a] for a in names], [reward[a] for a in names]))
            cases.append((success, steps + 1 == 5, all(term.values()), all(trunc.values())))
    env3, _ = mpe2_state(ref, version=3)
    assert env4.spec.name == "simple_spread-v4" and env3.spec.name == "simple_spread-v3"
    assert env4.spec.terminates and env3.spec.terminates
    # mpe2 1.2.0 itself: success terminates, on the last cycle too; otherwise the limit truncates.
    for success, last, term, trunc in cases:
        assert (term, trunc) == (success, last and not success)
    batch = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *states)
    noop = jnp.zeros((len(cases), 3), jnp.int32)
    for env in (env3, env4):
        obs, _, reward, term, trunc, _ = jax.jit(jax.vmap(env.step, in_axes=(None, 0, 0)))(
            jax.random.PRNGKey(0), batch, noop
        )
        np.testing.assert_allclose(obs, [o for o, _ in expected], atol=1e-5)
        np.testing.assert_allclose(reward, [r for _, r in expected], atol=1e-5)
        for i, (success, last, ref_term, ref_trunc) in enumerate(cases):
            want = (ref_term, ref_trunc)
            if env is env3 and success and last:
                want = (False, True)  # the documented v3/v4 difference
            assert (bool(term[i]), bool(trunc[i])) == want, (env.spec.name, SUCCESS_CASES[i // 3], i % 3)


def test_converter_accepts_aec_env_mid_episode():
    aec = simple_spread_v4.env(N=4, max_cycles=40)
    aec.reset(seed=3)
    for _ in range(2 * 4):  # two full cycles
        aec.step(1)
    env, state = mpe2_state(aec)
    assert env.spec.num_agents == 4 and env.spec.episode_limit == 40
    assert env.spec.name == "simple_spread-v4" and not env.spec.terminates
    assert int(state.step) == 2
    world = aec.unwrapped.world
    np.testing.assert_allclose(state.pos[:4], [a.state.p_pos for a in world.agents], atol=1e-6)
    np.testing.assert_allclose(state.vel[:4], [a.state.p_vel for a in world.agents], atol=1e-6)
    obs = env.observe(state)
    for i, name in enumerate(aec.possible_agents):
        np.testing.assert_allclose(obs[i], aec.observe(name), atol=1e-6)


def test_converter_accepts_v3_style_env():
    """An mpe2 < 1.2 environment (named simple_spread_v3, no radius or knn_mode) becomes the v3 world."""
    ref = simple_spread_v4.parallel_env(num_agent_neighbors=1, terminate_on_success=True)
    ref.reset(seed=1)
    raw = ref.unwrapped
    expected = [raw.observe(a) for a in ref.possible_agents]
    raw.metadata = {**raw.metadata, "name": "simple_spread_v3"}
    del raw.scenario.radius, raw.scenario.knn_mode
    env, state = mpe2_state(ref)
    assert env.spec.name == "simple_spread-v3" and env.spec.terminates
    assert env.agent_view.cap == 1 and env.agent_view.radius is None and env.agent_view.mode == "compact"
    np.testing.assert_allclose(env.observe(state), expected, atol=1e-6)
    assert mpe2_state(ref, version=4)[0].spec.name == "simple_spread-v4"


def test_converter_rejects_unmodelled_options():
    ref = simple_spread_v4.parallel_env(curriculum=True)
    ref.reset(seed=0)
    with pytest.raises(MarlaxError, match="curriculum"):
        mpe2_state(ref)
    ref = simple_spread_v4.parallel_env()
    ref.reset(seed=0)
    with pytest.raises(MarlaxError, match="version"):
        mpe2_state(ref, version=5)


def test_bad_options():
    with pytest.raises(MarlaxError, match="num_agents"):
        marlax.make("simple_spread-v3", num_agents=0)
    with pytest.raises(MarlaxError, match="local_ratio"):
        marlax.make("simple_spread-v3", local_ratio=1.5)
    with pytest.raises(MarlaxError, match="unknown option"):
        marlax.make("simple_spread-v3", n_agents=3)
    with pytest.raises(MarlaxError, match="num_agent_neighbors"):
        marlax.make("simple_spread-v4", num_agent_neighbors=0)
    with pytest.raises(MarlaxError, match="radius"):
        marlax.make("simple_spread-v4", radius=-1.0)
    with pytest.raises(MarlaxError, match="knn_mode"):
        marlax.make("simple_spread-v4", knn_mode="nearest")
    with pytest.raises(MarlaxError, match="version"):
        marlax.make("simple_spread-v4", version=5)


def test_spec_views_and_render():
    env = marlax.make("simple_spread-v3", num_agents=4, continuous_actions=True)
    spec = env.spec
    assert spec.obs_sizes == (24,) * 4 and spec.state_dim == 96 and spec.action_dim == 5
    assert not spec.discrete and spec.episode_limit == 25 and not spec.terminates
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


def test_partial_observation_sizes():
    """Compact slots: the cap (even above the group size) or the group; masked keeps the full layout."""
    v4 = marlax.make("simple_spread-v4", num_agents=4)
    assert v4.spec.name == "simple_spread-v4" and v4.spec.obs_sizes == (24,) * 4 and not v4.spec.terminates
    compact = marlax.make("simple_spread-v4", num_agents=4, num_agent_neighbors=1, num_landmark_neighbors=6)
    assert compact.spec.obs_sizes == (4 + 12 + 4,) * 4 and compact.spec.state_dim == 80
    assert marlax.make("simple_spread-v4", num_agents=4, radius=0.5).spec.obs_sizes == (24,) * 4
    masked = marlax.make("simple_spread-v4", num_agents=4, num_agent_neighbors=1, knn_mode="masked")
    assert masked.spec.obs_sizes == (24,) * 4


def test_partial_observation_on_a_built_state():
    """Agent 0 at the origin: landmarks at 0.3, 0.6 and 1.2 and agents at 0.5, 0.2 and 2 (entity order)."""
    pos = jnp.asarray(
        [[0.0, 0.0], [0.5, 0.0], [0.0, 0.2], [2.0, 0.0], [0.6, 0.0], [0.0, 0.3], [1.2, 0.0], [0.0, -3.0]],
        jnp.float32,
    )
    state = ParticleState(step=jnp.asarray(0), pos=pos, vel=jnp.zeros((8, 2)))

    def row(**options):
        env = marlax.make("simple_spread-v4", num_agents=4, **options)
        return np.asarray(jax.jit(env.observe)(state))[0, 4:]

    # compact, radius 1: landmarks nearest first (0.3, 0.6), the others hidden; agents 0.2, 0.5, one hidden
    np.testing.assert_allclose(
        row(radius=1.0), [0, 0.3, 0.6, 0, 0, 0, 0, 0] + [0, 0.2, 0.5, 0, 0, 0] + [0] * 6, atol=1e-6
    )
    # masked, cap 1: entity order, only the nearest shown
    np.testing.assert_allclose(
        row(num_agent_neighbors=1, num_landmark_neighbors=1, knn_mode="masked"),
        [0, 0, 0, 0.3, 0, 0, 0, 0] + [0, 0, 0, 0.2, 0, 0] + [0] * 6,
        atol=1e-6,
    )
    # compact, cap 2 for agents, cap 6 for the 4 landmarks (two empty slots)
    np.testing.assert_allclose(
        row(num_agent_neighbors=2, num_landmark_neighbors=6),
        [0, 0.3, 0.6, 0, 1.2, 0, 0, -3.0, 0, 0, 0, 0] + [0, 0.2, 0.5, 0] + [0] * 4,
        atol=1e-6,
    )


def test_reward_rules_on_a_built_state():
    """Two touching agents on two landmarks, the third far from the third landmark."""
    env = marlax.make("simple_spread-v3")
    pos = jnp.asarray([[0.0, 0.0], [0.2, 0.0], [2.0, 0.0], [0.0, 0.0], [0.2, 0.0], [2.0, 1.0]], jnp.float32)
    state = ParticleState(step=jnp.asarray(0), pos=pos, vel=jnp.zeros((6, 2)))
    reward, info = jax.jit(env._reward)(state)
    # global = -(0 + 0 + 1); locals: agents 0 and 1 collide (0.2 < 0.3).
    np.testing.assert_allclose(reward, [-0.5 - 0.5, -0.5 - 0.5, -0.5], atol=1e-6)
    assert float(info["collisions"]) == 1.0 and float(info["occupied_landmarks"]) == 2.0
