"""The curriculum's draws: trajectories by softmax(-d), offsets by the truncated geometric, the level
rule, and the switch to forward learning (chi-square tests at fixed seeds)."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from marlax.curriculum import demos as demos_module
from marlax.curriculum.backward import (
    BackwardCurriculum,
    CurriculumState,
    Start,
    offset_probabilities,
    trajectory_probabilities,
)
from marlax.curriculum.config import CurriculumConfig
from tests.curriculum.conftest import TINY_ID, TINY_OPTIONS

DRAWS = 20_000


def fake_demos(env, final_distance, length, limit, distance=None):
    """Demonstrations whose states are resets (the draws only index them) and given distances."""
    count = len(final_distance)
    _, state = jax.jit(env.reset)(jax.random.PRNGKey(1))
    # Every state a copy of one reset, its step count its index (so a start's state says where it came from).
    states = jax.tree_util.tree_map(lambda x: np.broadcast_to(np.asarray(x), (count, limit, *x.shape)), state)
    states = dataclasses.replace(
        states, step=np.broadcast_to(np.arange(limit, dtype=np.int32), (count, limit))
    )
    if distance is None:
        distance = np.tile(np.arange(limit, 0, -1, dtype=np.float32), (count, 1))
    return demos_module.Demos(
        TINY_ID, TINY_OPTIONS, "test", "test", states, np.zeros((count, limit, 2), np.int32),
        np.zeros((count, limit, 2), np.float32), np.asarray(distance, np.float32),
        np.asarray(final_distance, np.float32), np.asarray(length, np.int32),
    )  # fmt: skip


def draws(rule, level, n=DRAWS):
    keys = jax.random.split(jax.random.PRNGKey(7), n)
    traj, t = jax.jit(jax.vmap(lambda k: rule.draw(k, jnp.int32(level))))(keys)
    return np.asarray(traj), np.asarray(t)


def test_trajectories_are_drawn_by_softmax_of_minus_final_distance(tiny_env):
    final = np.array([0.0, 0.5, 1.0, 2.0, 4.0])
    demos = fake_demos(tiny_env, final, [10] * 5, 10)
    rule = BackwardCurriculum(tiny_env, demos, CurriculumConfig(demos="x"))
    traj, _ = draws(rule, 0)
    expected = trajectory_probabilities(final)
    np.testing.assert_allclose(expected, np.exp(-final) / np.exp(-final).sum())
    counts = np.bincount(traj, minlength=5)
    assert stats.chisquare(counts, expected * DRAWS).pvalue > 1e-3


@pytest.mark.parametrize("q, level", [(0.3, 4), (0.1, 6), (1.0, 3)])
def test_offsets_follow_the_truncated_geometric(tiny_env, q, level):
    options = CurriculumConfig(demos="x", q=q)
    rule = BackwardCurriculum(tiny_env, fake_demos(tiny_env, [0.0, 0.0], [10, 10], 10), options)
    _, t = draws(rule, level)
    k = 10 - 1 - t  # counted back from the last stored state
    p = offset_probabilities(q, level)
    assert p.sum() == pytest.approx(1.0)
    assert p[level] == pytest.approx(1.0 - sum(q * (1 - q) ** j for j in range(level)))
    counts = np.bincount(k, minlength=level + 1)
    assert counts.shape == (level + 1,)  # nothing beyond the level
    seen = p > 0
    if seen.sum() > 1:
        assert stats.chisquare(counts[seen], p[seen] * DRAWS).pvalue > 1e-3
    assert counts[seen].sum() == DRAWS


def test_offsets_stop_at_the_first_state_of_a_short_trajectory(tiny_env):
    demos = fake_demos(tiny_env, [0.0], [3], 10)
    rule = BackwardCurriculum(tiny_env, demos, CurriculumConfig(demos="x", q=0.01))
    _, t = draws(rule, 8, 2000)
    assert t.min() == 0 and t.max() == 2


def rule_state(level, episodes, successes):
    e = len(episodes)
    starts = Start(jnp.ones((e,), bool), jnp.full((e,), level), jnp.zeros((e,)))
    return CurriculumState(
        jnp.int32(level), starts, jnp.asarray(episodes, jnp.int32), jnp.asarray(successes, jnp.int32),
        jnp.zeros((5, e)),
    )  # fmt: skip


def test_the_level_advances_only_past_the_threshold(tiny_env):
    options = CurriculumConfig(demos="x", threshold=0.75, min_episodes=8, level_step=2, max_level=5)
    rule = BackwardCurriculum(tiny_env, fake_demos(tiny_env, [0.0], [10], 10), options)
    below = rule.advance(rule_state(1, [4, 4], [3, 2]))  # 5 / 8 < 0.75
    assert int(below.level) == 1 and below.level_episodes.sum() == 8
    at = rule.advance(rule_state(1, [4, 4], [3, 3]))  # 6 / 8 = 0.75
    assert int(at.level) == 3 and at.level_episodes.sum() == 0 and at.level_successes.sum() == 0
    few = rule.advance(rule_state(1, [3, 4], [3, 4]))  # every one a success, but only 7 episodes
    assert int(few.level) == 1
    top = rule.advance(rule_state(4, [4, 4], [4, 4]))  # capped at max_level
    assert int(top.level) == 5
    assert int(rule.advance(rule_state(5, [4, 4], [4, 4])).level) == 5


@pytest.mark.parametrize("reference", ["trajectory", "reset"])
def test_a_start_farther_than_the_initial_states_switches_to_a_normal_reset(tiny_env, reference):
    limit = 10
    # Distances along the trajectory: its first state at 3, then rising above 3 and falling to the goal.
    distance = np.array([[3.0, 5.0, 4.0, 3.5, 3.0, 2.9, 2.0, 1.5, 1.0, 0.5]] * 2, np.float32)
    demos = fake_demos(tiny_env, [0.0, 0.0], [limit, limit], limit, distance)
    options = CurriculumConfig(demos="x", q=0.05, forward_reference=reference)
    rule = BackwardCurriculum(tiny_env, demos, options)
    keys = jax.random.split(jax.random.PRNGKey(3), 400)
    level = jnp.int32(limit)

    def one(key):
        draw_key, reset_key = jax.random.split(key)  # the split start() makes
        traj, t = rule.draw(draw_key, level)
        reset_obs, reset_state = tiny_env.reset(reset_key)
        obs, (state, start) = rule.start(tiny_env, key, level)
        return traj, t, obs, reset_obs, tiny_env.distance_to_goal(reset_state), start

    traj, t, obs, reset_obs, d_reset, start = jax.device_get(jax.jit(jax.vmap(one))(keys))
    d_start = distance[traj, t]
    farther = d_start > (distance[traj, 0] if reference == "trajectory" else d_reset)
    assert 0 < farther.sum() < len(keys)  # both kinds were drawn
    np.testing.assert_array_equal(~start.backward, farther)
    np.testing.assert_array_equal(obs[farther], reset_obs[farther])
    starts = jax.tree_util.tree_map(lambda x: x[traj, t], demos.states)
    start_obs = jax.vmap(tiny_env.observe)(dataclasses.replace(starts, step=np.zeros_like(starts.step)))
    np.testing.assert_array_equal(obs[~farther], np.asarray(start_obs)[~farther])
    np.testing.assert_allclose(start.distance, np.where(farther, d_reset, d_start))
