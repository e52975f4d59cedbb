"""Two-robot base/goal coordination, grid and pixel arena: rules, features and invariants."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import marlax
from marlax.envs.grid import base_goal as bg
from marlax.errors import MarlaxError
from tests.envs.conformance import check_env

UP, DOWN, LEFT, RIGHT = bg.UP, bg.DOWN, bg.LEFT, bg.RIGHT
T = 24
PROPERTY = settings(max_examples=15, deadline=None, derandomize=True, database=None)


@functools.cache
def grid():
    return marlax.make("base_goal-v0")


@functools.cache
def arena():
    return marlax.make("base_goal_continuous-v0", num_headings=8, speeds=(10.0, 5.0))


@functools.cache
def stepper(env):
    return jax.jit(env.step)


def at(env, pos, step=0):
    return bg.BaseGoalState(step=jnp.asarray(step, jnp.int32), pos=jnp.asarray(pos, jnp.float32))


def move(env, state, actions):
    return stepper(env)(jax.random.PRNGKey(0), state, jnp.asarray(actions, jnp.int32))


@functools.cache
def rollout(env):
    """``(start pos [2, 2], actions [T, 2]) -> (pos [T+1, 2, 2], reward [T, 2], terminated [T], info)``."""

    def run(pos, actions):
        def body(state, act):
            _, new, reward, terminated, _, info = env.step(jax.random.PRNGKey(0), state, act)
            return new, (new.pos, reward, terminated, info)

        _, (traj, reward, terminated, info) = jax.lax.scan(body, at(env, pos), actions)
        return jnp.concatenate([pos[None], traj]), reward, terminated, info

    return jax.jit(run)


def test_conformance_arena():
    check_env(
        marlax.make(
            "base_goal_continuous-v0",
            max_steps=20,
            num_headings=8,
            start_noise=3.0,
            move_noise=1.0,
            observation="critic",
            task="return",
        )
    )


def test_spec():
    for env in (grid(), arena()):
        assert env.spec.num_agents == 2 and env.spec.agent_types == (0, 0) and env.spec.shared_reward
        assert env.spec.obs_dim == env.spec.state_dim == 10
    assert grid().spec.action_dim == 4 and arena().spec.action_dim == 16
    assert marlax.make("base_goal_continuous-v0").spec.action_dim == 4
    assert marlax.make("base_goal-v0", observation="critic").spec.obs_dim == 3


# One impossible option combination per rule, for the grid ("base_goal-v0") or the arena
# ("base_goal_continuous-v0"), with what the one-line error must say.
BAD_OPTIONS = {
    "unknown_task": ("base_goal_continuous-v0", dict(task="sideways"), "task 'sideways' is not one of"),
    "unknown_observation": ("base_goal-v0", dict(observation="pixels"), "observation 'pixels' is not one of"),
    "one_base": ("base_goal-v0", dict(bases=[[1, 1]]), r"bases must be two \(x, y\) pairs"),
    "goal_off_grid": ("base_goal-v0", dict(goals=[[1, 1], [40, 1]]), r"goals .* must lie in \[0, 29\]"),
    "landmark_off_arena": (
        "base_goal_continuous-v0",
        dict(landmarks=[[1, 1], [401, 1]]),
        r"landmarks .* must lie in \[0, 400\]",
    ),
    "tiny_grid": ("base_goal-v0", dict(size=1), "size must be at least 2, got 1"),
    "empty_arena": ("base_goal_continuous-v0", dict(size=0.0), "size must be positive, got 0"),
    "no_steps": ("base_goal-v0", dict(max_steps=0), "max_steps must be at least 1, got 0"),
    "no_goal_radius": (
        "base_goal-v0",
        dict(goal_radius=0.0),
        "goal_radius and collision_radius must be positive",
    ),
    "no_collision_radius": (
        "base_goal_continuous-v0",
        dict(collision_radius=-1.0),
        "success_radius and collision_radius must be positive, got 5, -1",
    ),
    "negative_noise": ("base_goal_continuous-v0", dict(move_noise=-1.0), "must be at least 0, got 0, -1"),
    "six_headings": ("base_goal_continuous-v0", dict(num_headings=6), "num_headings must be 4 or 8, got 6"),
    "no_speeds": ("base_goal_continuous-v0", dict(speeds=()), "speeds must be positive"),
    "negative_speed": ("base_goal_continuous-v0", dict(speeds=(10.0, -1.0)), "speeds must be positive"),
    "speed_beyond_the_arena": (
        "base_goal_continuous-v0",
        dict(speeds=(500.0,)),
        r"at most size 400 \(a longer move always leaves the arena\)",
    ),
    "bases_on_one_cell": (
        "base_goal-v0",
        dict(bases=[[3, 3], [3, 3]]),
        "outbound task starts the robots on the bases, 0 apart: closer than the collision radius 1",
    ),
    "return_from_touching_landmarks": (
        "base_goal_continuous-v0",
        dict(task="return", landmarks=[[200.0, 200.0], [205.0, 200.0]]),
        "return task starts the robots on the landmarks, 5 apart: closer than the collision radius 10",
    ),
    "goals_too_close_to_share": (
        "base_goal-v0",
        dict(goals=[[5, 5], [5, 5]], goal_radius=0.5),
        r"targets \(the goals\) cannot both be reached without a collision",
    ),
    "landmarks_too_close_to_share": (
        "base_goal_continuous-v0",
        dict(landmarks=[[200.0, 200.0], [205.0, 200.0]], success_radius=2.0),
        "robots within success_radius 2 of each are less than 9 apart, inside the collision radius 10",
    ),
}


@pytest.mark.parametrize("env_id, options, match", list(BAD_OPTIONS.values()), ids=list(BAD_OPTIONS))
def test_bad_options(env_id, options, match):
    with pytest.raises(MarlaxError, match=match) as err:
        marlax.make(env_id, **options)
    assert "\n" not in str(err.value)


def test_close_targets_that_can_be_shared_are_allowed():
    """Targets close together are fine while robots can hold both without colliding: goals on one
    cell (two neighbouring cells lie within the radius 2), neighbouring goals with radius 0.5 (each
    robot on its own), landmarks 5 px apart with the default success radius (robots up to 15 apart)."""
    assert marlax.make("base_goal-v0", goals=[[5, 5], [5, 5]]).spec.num_agents == 2
    marlax.make("base_goal-v0", goals=[[5, 5], [6, 5]], goal_radius=0.5)  # each robot on its own goal
    marlax.make("base_goal_continuous-v0", landmarks=[[200.0, 200.0], [205.0, 200.0]])


def test_table1_and_critic_features_at_the_start():
    obs, state = grid().reset(jax.random.PRNGKey(0))
    np.testing.assert_array_equal(state.pos, [[7, 7], [7, 21]])
    phi = np.array([7, 7, 14, 7, 7, -7, 14, -7, 0, 14]) / 30
    np.testing.assert_allclose(grid().global_state(state), phi, rtol=1e-6)
    np.testing.assert_allclose(obs[0], phi, rtol=1e-6)
    # Robot 1 sees itself as the 1st agent.
    np.testing.assert_allclose(obs[1], np.array([7, -7, 14, -7, 7, 7, 14, 7, 0, -14]) / 30, rtol=1e-6)
    raw = bg.BaseGoal(observation="critic", normalize=False, self_first=False)
    obs, state = raw.reset(jax.random.PRNGKey(0))
    critic = [np.sqrt(98), np.sqrt(245), 14]
    np.testing.assert_allclose(obs, [critic, critic], rtol=1e-6)
    np.testing.assert_allclose(raw.global_state(state), critic, rtol=1e-6)
    pos = bg.BaseGoal(observation="position")
    expected = np.array([[7, 7, 7, 21], [7, 21, 7, 7]]) / 30
    np.testing.assert_allclose(pos.reset(jax.random.PRNGKey(0))[0], expected, rtol=1e-6)


def test_grid_moves_and_edges():
    state = at(grid(), [[0, 5], [10, 29]])
    _, new, reward, terminated, *_ = move(grid(), state, [LEFT, UP])
    np.testing.assert_array_equal(new.pos, state.pos)
    np.testing.assert_array_equal(reward, [-1, -1])
    _, new, *_ = move(grid(), state, [RIGHT, DOWN])
    np.testing.assert_array_equal(new.pos, [[1, 5], [10, 28]])


def test_grid_collision_and_pass():
    state = at(grid(), [[10, 10], [12, 10]])
    _, new, reward, terminated, truncated, info = move(grid(), state, [RIGHT, LEFT])
    np.testing.assert_array_equal(reward, [-100, -100])
    assert bool(terminated) and bool(info["collision"]) and not bool(truncated)
    # On the grid robots that swap cells pass each other (the paper counts only a shared cell).
    _, new, reward, terminated, *_ = move(grid(), at(grid(), [[10, 10], [11, 10]]), [RIGHT, LEFT])
    np.testing.assert_array_equal(new.pos, [[11, 10], [10, 10]])
    assert not bool(terminated) and float(reward[0]) == -1


def test_grid_goal_radius():
    # Diagonal neighbour (distance sqrt 2) of goal 2, and goal 1 itself: success with either assignment.
    _, _, reward, terminated, _, info = move(grid(), at(grid(), [[20, 16], [14, 13]]), [DOWN, UP])
    assert bool(terminated) and bool(info["success"]) and float(reward[1]) == 10
    # Distance exactly 2 is not "less than two".
    _, _, reward, terminated, *_ = move(grid(), at(grid(), [[14, 11], [21, 11]]), [UP, UP])
    assert not bool(terminated) and float(reward[0]) == -1
    exact = bg.BaseGoal(goal_radius=1.0)
    _, _, _, terminated, *_ = jax.jit(exact.step)(
        jax.random.PRNGKey(0), at(exact, [[14, 13], [20, 14]]), jnp.array([UP, RIGHT])
    )
    assert bool(terminated)


def test_grid_shortest_paths_solve_the_task():
    # Robot 0: 7 right, 7 up to goal 1, then paces; robot 1: 14 right, 6 down into goal 2's radius.
    a0 = [RIGHT] * 7 + [UP] * 7 + [UP, DOWN] * 5
    a1 = [RIGHT] * 14 + [DOWN] * 10
    env = grid()
    obs, state = env.reset(jax.random.PRNGKey(0))
    total, steps = 0.0, 0
    for act in zip(a0, a1, strict=True):
        _, state, reward, terminated, truncated, info = move(env, state, act)
        total += float(reward[0])
        steps += 1
        if terminated:
            break
    assert steps == 20 and bool(info["success"]) and total == -19 + 10
    np.testing.assert_array_equal(state.pos, [[14, 14], [21, 15]])


def test_time_limit_truncates():
    _, _, _, terminated, truncated, _ = move(grid(), at(grid(), [[0, 0], [29, 29]], step=99), [UP, DOWN])
    assert bool(truncated) and not bool(terminated)


def test_arena_tasks_and_moves():
    env = bg.BaseGoalContinuous(task="return")
    _, state = env.reset(jax.random.PRNGKey(0))
    np.testing.assert_array_equal(state.pos, [[200, 200], [300, 200]])
    np.testing.assert_array_equal(env.targets, [[100, 100], [100, 300]])
    # Heading 5 is the up-right diagonal; the second robot would leave the arena.
    _, new, *_ = move(arena(), at(arena(), [[100, 100], [395, 200]]), [5, RIGHT])
    diagonal = 100 + 10 / np.sqrt(2)
    np.testing.assert_allclose(new.pos, [[diagonal, diagonal], [395, 200]], rtol=1e-6)
    _, new, *_ = move(arena(), at(arena(), [[100, 100], [50, 50]]), [8 + UP, 8 + LEFT])  # the 5 px speed
    np.testing.assert_allclose(new.pos, [[100, 105], [45, 50]])


def test_arena_success_and_collisions():
    env = arena()
    _, _, reward, terminated, _, info = move(env, at(env, [[200, 194], [296, 210]]), [UP, DOWN])
    assert bool(terminated) and bool(info["success"]) and float(reward[0]) == 100  # 4 px from each landmark
    _, _, reward, terminated, *_ = move(env, at(env, [[200, 185], [290, 200]]), [UP, RIGHT])
    assert not bool(terminated) and float(reward[0]) == -1  # exactly 5 px away is not inside
    # Head-on robots that would swap places collide on the way.
    _, new, reward, terminated, _, info = move(env, at(env, [[150, 150], [160, 150]]), [RIGHT, LEFT])
    assert bool(terminated) and bool(info["collision"]) and float(reward[1]) == -1000
    endpoint = bg.BaseGoalContinuous(swept_collision=False)
    out = jax.jit(endpoint.step)(
        jax.random.PRNGKey(0), at(endpoint, [[150, 150], [160, 150]]), jnp.array([RIGHT, LEFT])
    )
    assert not bool(out[3])
    # Ending exactly 10 px apart is not a collision.
    _, _, _, terminated, *_ = move(env, at(env, [[150, 150], [150, 180]]), [UP, DOWN])
    assert not bool(terminated)


def test_progress_reward_pays_each_px_of_progress_under_the_better_pairing():
    env = marlax.make("base_goal_continuous-v0", progress_reward=0.2)
    # Landmarks (200, 200) and (300, 200): robot 0 moves 10 px up towards its own, robot 1 stays
    # clear of both (a move right, 10 px nearer landmark 1 as well).
    _, _, reward, *_ = move(env, at(env, [[200, 100], [250, 300]]), [UP, RIGHT])
    before = np.hypot(0, 100) + np.hypot(50, 100)
    after = np.hypot(0, 90) + np.hypot(40, 100)
    np.testing.assert_allclose(float(reward[0]), -1 + 0.2 * (before - after), rtol=1e-5)
    # Robots nearer the other's landmark are judged by the swapped pairing, as success is.
    swapped = at(env, [[300, 100], [200, 300]])
    _, _, reward, *_ = move(env, swapped, [UP, DOWN])
    np.testing.assert_allclose(float(reward[0]), -1 + 0.2 * 20, rtol=1e-5)
    # Off by default: the paper's sparse reward.
    plain = arena()
    _, _, reward, *_ = move(plain, at(plain, [[200, 100], [250, 300]]), [UP, RIGHT])
    assert float(reward[0]) == -1
    with pytest.raises(MarlaxError, match="progress_reward must be at least 0"):
        marlax.make("base_goal_continuous-v0", progress_reward=-1.0)


def test_own_targets_count_robot_i_at_target_i_only():
    # Each robot one step from the other's landmark: a success by default, not with own targets.
    for own, succeeds in ((False, True), (True, False)):
        env = marlax.make("base_goal_continuous-v0", own_targets=own, progress_reward=0.2)
        _, _, reward, terminated, _, info = move(env, at(env, [[300, 194], [200, 206]]), [UP, DOWN])
        assert bool(info["success"]) is succeeds and bool(terminated) is succeeds
        # The shaping follows the pairing success is judged by: own targets pay for the long way.
        cost = float(env.target_cost(at(env, [[300, 194], [200, 206]])))
        expected = np.hypot(100, 6) * 2 if own else 12.0
        np.testing.assert_allclose(cost, expected, rtol=1e-5)
    env = marlax.make("base_goal_continuous-v0", own_targets=True)
    _, _, _, terminated, _, info = move(env, at(env, [[200, 194], [300, 206]]), [UP, DOWN])
    assert bool(info["success"]) and bool(terminated)


def test_noise_moves_robots_off_the_lattice():
    env = bg.BaseGoalContinuous(start_noise=3.0, move_noise=1.0)
    _, state = jax.jit(env.reset)(jax.random.PRNGKey(1))
    assert np.all(np.abs(np.asarray(state.pos) - env.start) <= 3.0) and not np.allclose(state.pos, env.start)
    _, new, *_ = jax.jit(env.step)(jax.random.PRNGKey(2), state, jnp.array([UP, UP]))
    step = np.asarray(new.pos - state.pos)
    assert not np.allclose(step, [[0, 10], [0, 10]]) and np.allclose(step, [[0, 10], [0, 10]], atol=5.0)


starts = st.tuples(*[st.integers(0, 29)] * 4).filter(lambda p: p[:2] != p[2:])


@PROPERTY
@given(start=starts, actions=st.lists(st.integers(0, 3), min_size=2 * T, max_size=2 * T))
def test_grid_invariants(start, actions):
    env = grid()
    actions = np.asarray(actions, np.int32).reshape(T, 2)
    pos, reward, terminated, info = jax.device_get(
        rollout(env)(jnp.asarray(start, jnp.float32).reshape(2, 2), jnp.asarray(actions))
    )
    goals = env.goals
    for t in range(T):
        p, q = pos[t], pos[t + 1]
        assert np.all((q >= 0) & (q <= 29)) and np.all(q == np.round(q)), "robots stay on grid cells"
        step = bg.HEADINGS[actions[t]]
        stayed = np.all(q == p, axis=-1)
        np.testing.assert_array_equal(q[~stayed], (p + step)[~stayed])
        for target in (p + step)[stayed]:
            assert target.min() < 0 or target.max() > 29, "only a move off the grid fails"
        assert reward[t, 0] == reward[t, 1], "the reward is the team's"
        same = bool(np.all(q[0] == q[1]))
        d = np.linalg.norm(q[:, None] - goals[None], axis=-1) < 2
        reached = (d[0, 0] and d[1, 1]) or (d[0, 1] and d[1, 0])
        expected = -100 if same else (10 if reached else -1)
        assert reward[t, 0] == expected and bool(terminated[t]) == (expected != -1)
        assert bool(info["collision"][t]) == same
        if terminated[t]:
            break


@PROPERTY
@given(
    start=st.tuples(*[st.floats(0, 400, width=32)] * 4),
    actions=st.lists(st.integers(0, 15), min_size=2 * T, max_size=2 * T),
)
def test_arena_invariants(start, actions):
    env = arena()
    actions = np.asarray(actions, np.int32).reshape(T, 2)
    pos, reward, terminated, info = jax.device_get(
        rollout(env)(jnp.asarray(start, jnp.float32).reshape(2, 2), jnp.asarray(actions))
    )
    for t in range(T):
        p, q = pos[t], pos[t + 1]
        assert np.all((q >= 0) & (q <= 400)), "robots stay in the arena"
        length = np.linalg.norm(q - p, axis=-1)
        speed = np.where(actions[t] < 8, 10.0, 5.0)
        assert np.all(np.isclose(length, 0, atol=1e-3) | np.isclose(length, speed, atol=1e-3))
        # Closest approach while both move straight, sampled finely.
        frac = np.linspace(0, 1, 401)[:, None]
        gap = np.linalg.norm((p[0] - p[1]) + frac * ((q[0] - q[1]) - (p[0] - p[1])), axis=-1).min()
        collision = bool(info["collision"][t])
        if gap < 9.99:
            assert collision
        if collision:
            assert gap < 10.01 and reward[t, 0] == -1000
        if not terminated[t]:
            assert reward[t, 0] == -1
        if terminated[t]:
            break


def test_render():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    for env in (grid(), arena()):
        fig, ax = plt.subplots()
        env.render(env.reset(jax.random.PRNGKey(0))[1], ax)
        assert "step 0" in ax.get_title()
        plt.close(fig)
