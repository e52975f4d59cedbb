"""simple_tag-v3/-v4: parity with mpe2 1.2.0's simple_tag_v4, the episode-end rules, rewards and padding.

mpe2 1.2.0 ships only ``simple_tag_v4``. Without ``terminate_on_success`` v3
and v4 are the same scenario, so the v3 world is checked against it directly;
with it they differ only when success comes on the last cycle (v3:
truncated, v4: terminated), which ``test_last_cycle_success_v3_v4`` checks
transition by transition.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import marlax
from marlax.envs.core import Box
from marlax.envs.particle.physics import ParticleState
from marlax.envs.particle.simple_tag import boundary_penalty
from marlax.errors import MarlaxError
from tests.envs.mpe2_parity import check_episodes as parity_episodes
from tests.envs.mpe2_parity import (
    marlax_transitions,
    reference_episodes,
    reference_transitions,
)
from tests.reference_packages import require

simple_tag_v4 = require("mpe2.simple_tag_v4")

SEEDS = range(12)
STEPS = 25


def check_episodes(options, version, seeds):
    """Whole float64 episodes: equal observations (true sizes, zero padding), rewards, states and ends."""
    ep, got = parity_episodes(
        simple_tag_v4.parallel_env(**options), "simple_tag", options, version, seeds, STEPS
    )
    # The padding of good agents' rows is zero (the reference rows were zero-padded too).
    sizes = ep.env.spec.obs_sizes
    assert np.all(got["obs"][:, :, sizes.index(min(sizes)) :, min(sizes) :] == 0)
    return ep, got


@pytest.mark.parametrize(
    "options",
    [
        dict(),
        dict(continuous_actions=True),
        dict(num_good=2, num_adversaries=4, num_obstacles=3, max_cycles=30),
    ],
    ids=["discrete", "continuous", "2good-4adv-3obst"],
)
def test_v3_parity_with_mpe2(options):
    """Same states, same actions: equal observations (true sizes, zero padding), rewards, states.

    Checked in float64 (``jax.enable_x64``); what remains is mpe2 rounding its
    observations to float32.
    """
    _, got = check_episodes(options, 3, SEEDS)
    assert not got["terminated"].any()


@pytest.mark.parametrize(
    "options",
    [
        dict(terminate_on_success=True),
        dict(num_good=2, num_adversaries=2, radius=0.9),
        dict(num_good=2, num_adversaries=3, num_obstacles=3, num_agent_neighbors=2, num_landmark_neighbors=4),
        dict(num_good=2, num_adversaries=3, radius=1.0, num_agent_neighbors=3, knn_mode="masked"),
        dict(num_obstacles=0, num_landmark_neighbors=2, terminate_on_success=True),
    ],
    ids=["success", "radius", "caps-compact", "radius-caps-masked", "no-obstacles-landmark-cap"],
)
def test_v4_parity_with_mpe2(options):
    """simple_tag-v4 with mpe2 1.2.0's options, whole float64 episodes (ended early on success)."""
    ep, got = check_episodes(options, 4, range(8))
    if options.get("terminate_on_success"):
        assert ep.terminated.any(), "no episode ended on success: the termination rule went untested"


@pytest.mark.parametrize(
    ("options", "version"),
    [(dict(), 3), (dict(num_good=2, num_agent_neighbors=2, radius=1.0), 4)],
    ids=["v3", "v4-radius-cap"],
)
def test_transitions_float32(options, version):
    """float32 steps from every recorded mpe2 state match mpe2's next observation and reward.

    Whole float32 episodes drift from float64 ones once agents are in deep
    contact (the contact force amplifies rounding ~2x per step), so float32 is
    checked one transition at a time and float64 over whole episodes.
    """
    ref = simple_tag_v4.parallel_env(**options)
    ep = reference_episodes(ref, SEEDS, STEPS, False, version=version)
    got = marlax_transitions(ep, jnp.float32)
    np.testing.assert_allclose(got["obs"], ep.obs[:, 1:], atol=1e-5, rtol=0)
    np.testing.assert_allclose(got["reward"], ep.reward, atol=1e-5, rtol=0)


def test_last_cycle_success_v3_v4():
    """From identical states and actions: v3 and v4 agree except on a success at the last cycle.

    Every world recorded in episodes that end on success (the good agent
    caught) is stepped again by mpe2 1.2.0 and both marlax versions, once as
    the step it was and once as the last cycle (``max_cycles - 1`` steps
    taken). Observations and rewards agree everywhere; v4's ends equal
    mpe2's; v3's too, except that a last-cycle success is truncated instead
    of terminated (mpe2's v3 tested the time limit first).
    """
    ref = simple_tag_v4.parallel_env(terminate_on_success=True, num_obstacles=0, max_cycles=STEPS)
    ep = reference_episodes(ref, range(6), STEPS, False)
    env3 = marlax.make("simple_tag-v3", num_obstacles=0, max_cycles=STEPS, terminate_on_success=True)
    env4 = ep.env
    assert env4.spec.name == "simple_tag-v4" and env3.spec.name == "simple_tag-v3"
    for step in (None, STEPS - 1):
        want = reference_transitions(ref, ep, step) if step is not None else None
        if want is None:  # as recorded: mpe2's own steps
            want = {"obs": ep.obs[:, 1:], "reward": ep.reward, "terminated": ep.terminated}
            want["truncated"] = ep.truncated
            keep = ep.valid
        else:
            keep = np.ones_like(ep.valid)
        success = want["terminated"]
        assert success[keep].any() and not success[keep].all()
        for env in (env3, env4):
            got = marlax_transitions(ep, jnp.float32, step=step, env=env)
            np.testing.assert_allclose(got["obs"][keep], want["obs"][keep], atol=1e-5, rtol=0)
            np.testing.assert_allclose(got["reward"][keep], want["reward"][keep], atol=1e-5, rtol=0)
            term, trunc = want["terminated"], want["truncated"]
            if env is env3 and step is not None:  # the documented v3/v4 difference
                term, trunc = np.zeros_like(term), trunc | term
            np.testing.assert_array_equal(got["terminated"][keep], term[keep])
            np.testing.assert_array_equal(got["truncated"][keep], trunc[keep])
            assert not np.any(got["terminated"] & got["truncated"])
        if step is not None:
            assert want["truncated"][~success].all() and not want["truncated"][success].any()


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
    with pytest.raises(MarlaxError, match="num_landmark_neighbors"):
        marlax.make("simple_tag-v4", num_landmark_neighbors=0)
    with pytest.raises(MarlaxError, match="version"):
        marlax.make("simple_tag-v3", version=2)


def test_partial_observation_sizes():
    """Compact agent slots give every role one velocity pair per slot; masked keeps the full layout."""
    v4 = marlax.make("simple_tag-v4", terminate_on_success=True)
    assert v4.spec.obs_sizes == (16, 16, 16, 14) and v4.spec.terminates and v4.spec.name == "simple_tag-v4"
    compact = marlax.make("simple_tag-v4", num_agent_neighbors=2, num_landmark_neighbors=3)
    assert compact.spec.obs_sizes == (4 + 6 + 4 + 4,) * 4 and compact.spec.state_dim == 72
    assert marlax.make("simple_tag-v4", radius=0.5).spec.obs_sizes == (4 + 4 + 6 + 6,) * 4
    masked = marlax.make("simple_tag-v4", num_agent_neighbors=1, knn_mode="masked")
    assert masked.spec.obs_sizes == (16, 16, 16, 14)


def test_partial_observation_on_a_built_state():
    """Only seen good agents give their velocities: in slots (compact) or in place (masked)."""
    # adversaries 0, 1 and good agents 2, 3; agent 0 at the origin sees 1 at 0.5, 2 at 0.3, 3 at 1.5
    pos = jnp.asarray([[0.0, 0.0], [0.5, 0.0], [0.0, 0.3], [1.5, 0.0], [0.0, 3.0]], jnp.float32)
    vel = jnp.asarray([[0.1, 0.0], [0.2, 0.0], [0.3, 0.0], [0.4, 0.0], [0.0, 0.0]], jnp.float32)
    state = ParticleState(step=jnp.asarray(0), pos=pos, vel=vel)

    def row(**options):
        env = marlax.make("simple_tag-v4", num_adversaries=2, num_good=2, num_obstacles=1, **options)
        return np.asarray(jax.jit(env.observe)(state))[0, 4:]

    # compact, cap 2: obstacle hidden by the radius; agents 2 then 1; velocities: agent 2's, zero (adversary)
    np.testing.assert_allclose(
        row(num_agent_neighbors=2, radius=1.0), [0, 0] + [0, 0.3, 0.5, 0] + [0.3, 0, 0, 0], atol=1e-6
    )
    # masked, cap 2: agent order 1, 2, 3 with 3 hidden; good velocities in order (2's, 3's hidden)
    np.testing.assert_allclose(
        row(num_agent_neighbors=2, knn_mode="masked"),
        [0, 3.0] + [0.5, 0, 0, 0.3, 0, 0] + [0.3, 0, 0, 0],
        atol=1e-6,
    )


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


def test_force_actions_are_the_continuous_forces_themselves():
    """Forces (fx, fy) in [-1, 1] move agents exactly as mpe2's five values with the same force."""
    force = marlax.make("simple_tag-v4", num_adversaries=2, num_good=1, num_obstacles=1, force_actions=True)
    five = marlax.make(
        "simple_tag-v4", num_adversaries=2, num_good=1, num_obstacles=1, continuous_actions=True
    )
    assert force.spec.action_spaces == (Box(-1.0, 1.0, (2,)),) * 3 and force.continuous
    pos = jnp.asarray([[0.0, 0.0], [0.5, 0.5], [-0.5, 0.2], [0.0, 0.9]], jnp.float32)
    state = ParticleState(step=jnp.asarray(0), pos=pos, vel=jnp.zeros((4, 2)))
    f = jnp.asarray([[0.5, -0.25], [-1.0, 1.0], [3.0, 0.0]], jnp.float32)  # the last is clipped to 1
    a5 = jnp.asarray([[0, 0, 0.5, 0.25, 0], [0, 1.0, 0, 0, 1.0], [0, 0, 1.0, 0, 0]], jnp.float32)
    _, got, *_ = jax.jit(force.step)(jax.random.PRNGKey(0), state, f)
    _, want, *_ = jax.jit(five.step)(jax.random.PRNGKey(0), state, a5)
    np.testing.assert_array_equal(np.asarray(got.vel), np.asarray(want.vel))
    # An adversary's acceleration is 3: force 0.5 -> dv = 0.5 * 3 * 0.1 = 0.15 along x.
    np.testing.assert_allclose(np.asarray(got.vel[0]), [0.15, -0.075], atol=1e-6)


def test_the_tracking_papers_setting():
    """4 predators, 2 prey, no obstacles, 100-step episodes, forces, per-agent capture reward."""
    env = marlax.make(
        "simple_tag-v4",
        num_adversaries=4,
        num_good=2,
        num_obstacles=0,
        max_cycles=100,
        force_actions=True,
        capture_reward="individual",
    )
    assert env.spec.num_agents == 6 and env.spec.episode_limit == 100
    # own velocity and position, 5 others, the velocities of 2 prey (predator) or of the other prey (prey)
    assert env.spec.obs_sizes == (4 + 10 + 4,) * 4 + (4 + 10 + 2,) * 2
    with pytest.raises(MarlaxError, match="capture_reward"):
        marlax.make("simple_tag-v4", capture_reward="team")


def test_individual_capture_reward_and_tracking_metrics_on_a_built_state():
    """Adversaries 0 and 1 touch prey 3; prey 4 is free; every adversary is nearest prey 3."""
    options = dict(num_adversaries=3, num_good=2, num_obstacles=0)
    shared = marlax.make("simple_tag-v4", **options)
    own = marlax.make("simple_tag-v4", capture_reward="individual", **options)
    pos = jnp.asarray([[0.0, 0.0], [0.0, 0.2], [0.3, 0.1], [0.0, 0.1], [0.0, -0.8]], jnp.float32)
    state = ParticleState(step=jnp.asarray(0), pos=pos, vel=jnp.zeros((5, 2)))
    reward, info = jax.jit(shared._reward)(state)
    np.testing.assert_allclose(reward, [20.0, 20.0, 20.0, -20.0, 0.0], atol=1e-6)
    reward, info = jax.jit(own._reward)(state)
    np.testing.assert_allclose(reward, [10.0, 10.0, 0.0, -20.0, 0.0], atol=1e-6)
    assert float(info["catches"]) == 2.0
    assert float(info["prey_covered"]) == 0.5
    spread = (0.2 + np.hypot(0.3, 0.1) + np.hypot(0.3, 0.1)) / 3  # pairs (0,1), (0,2), (1,2)
    np.testing.assert_allclose(float(info["predator_spread"]), spread, rtol=1e-6)
    assert float(info["clumped"]) == 1.0
    # Adversary 2 moves next to prey 4: no longer all on one prey.
    pos2 = pos.at[2].set([0.0, -0.7])
    _, info = jax.jit(own._reward)(ParticleState(step=jnp.asarray(0), pos=pos2, vel=jnp.zeros((5, 2))))
    assert float(info["clumped"]) == 0.0 and float(info["prey_covered"]) == 1.0


def test_clumping_rate_counts_episodes_clumped_for_most_of_their_steps():
    """Predators that never move stay where they spawned: each episode's clumped share is fixed by
    the spawn, and the episode counts as clumped when that share exceeds one half."""
    from marlax.experiment.evaluate import episodes
    from marlax.networks.policy import PolicyConfig, mlp_policy
    from marlax.sharing.assignment import Assignment

    env = marlax.make("simple_tag-v4", num_adversaries=3, num_good=2, num_obstacles=0, max_cycles=6)
    spec = env.spec
    sizes = PolicyConfig(spec.obs_dim, spec.action_dim, spec.obs_dim, False)
    policy = mlp_policy(sizes, Assignment((0,) * 5))
    params = policy.init(jax.random.PRNGKey(0))
    out = jax.jit(lambda k: episodes(env, policy, params, k, 64, "random"))(jax.random.PRNGKey(1))
    rate = np.asarray(out["clumping_rate"])
    assert set(np.unique(rate)) <= {0.0, 1.0}
    np.testing.assert_array_equal(rate, (np.asarray(out["clumped"]) > 0.5).astype(np.float32))
    assert 0 < rate.sum() < 64  # some episodes are clumped and some are not
