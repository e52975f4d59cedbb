"""football-v0: GRF's observation layout, scoring, academy ends, restarts, errors (its conformance
check runs in tests/envs/test_registry.py, with :data:`SMALL`).

Every test that steps the world shares one of two compiled steps (an academy scenario and 5_vs_5),
built once per module, and hand-builds its states (any state is a valid start).
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import marlax
from marlax.envs.football import constants as C
from marlax.errors import MarlaxError

# The options tests/envs/test_registry.py checks the world with, so the compiled programs are shared.
SMALL = {"scenario": "academy_pass_and_shoot_with_keeper", "max_steps": 8}


@functools.cache
def world(scenario: str, **options):
    """``(env, jitted step)`` built once per scenario and options."""
    env = marlax.make("football-v0", scenario=scenario, **options)
    return env, jax.jit(env.step)


def free_ball(state, xyz, vel, last_touch=0):
    """``state`` with a loose ball at ``xyz`` moving at ``vel`` per step."""
    return state.replace(
        ball_pos=jnp.asarray(xyz, jnp.float32),
        ball_vel=jnp.asarray(vel, jnp.float32),
        owner=jnp.asarray(-1, jnp.int32),
        last_touch=jnp.asarray(last_touch, jnp.int32),
        game_mode=jnp.asarray(C.NORMAL, jnp.int32),
    )


def test_simple115v2_layout():
    env = marlax.make("football-v0", scenario="academy_3_vs_1_with_keeper")  # 4 left, 2 right players
    obs, state = env.reset(jax.random.PRNGKey(0))
    obs = np.asarray(obs)
    assert obs.shape == (3, 115) and env.spec.obs_dim == 115
    left = np.asarray(env.teams.home[:4]).reshape(-1)
    right = np.asarray(env.teams.home[4:]).reshape(-1)
    for row in obs:
        np.testing.assert_allclose(row[0:8], left)
        np.testing.assert_array_equal(row[8:22], -1.0)  # missing left players
        np.testing.assert_array_equal(row[22:30], 0.0)  # standing still
        np.testing.assert_array_equal(row[30:44], -1.0)
        np.testing.assert_allclose(row[44:48], right)
        np.testing.assert_array_equal(row[48:66], -1.0)
        np.testing.assert_array_equal(row[70:88], -1.0)
        np.testing.assert_allclose(row[88:91], [0.62, 0.0, C.BALL_REST_Z])  # on the grass, in metres
        np.testing.assert_array_equal(row[94:97], [1, 0, 0])  # loose at the start, as in GRF
        np.testing.assert_array_equal(row[108:115], np.eye(7)[C.NORMAL])
    # Each agent sees itself as the active player: outfield players 1, 2, 3 (the keeper is slot 0).
    np.testing.assert_array_equal(obs[:, 97:108], np.eye(11)[[1, 2, 3]])
    assert env.global_state(state).shape == (115,) and not np.any(np.asarray(env.global_state(state))[97:108])
    ent = env.entities(state)
    assert ent.pos.shape == (7, 2) and list(np.asarray(ent.kind)) == [0, 0, 0, 0, 1, 1, 2]
    assert bool(np.asarray(env.action_mask(state)).all())


def test_controlled_takes_outfield_players_first_then_the_keeper():
    assert list(
        marlax.make("football-v0", scenario="academy_3_vs_1_with_keeper", controlled=2).controlled
    ) == [1, 2]
    assert list(
        marlax.make("football-v0", scenario="academy_3_vs_1_with_keeper", controlled=4).controlled
    ) == [1, 2, 3, 0]
    eleven = marlax.make("football-v0", scenario="11_vs_11_easy_stochastic", controlled=1)
    assert eleven.spec.num_agents == 1 and eleven.difficulty == 0.05 and eleven.spec.episode_limit == 3000
    assert marlax.make("football-v0", scenario="11_vs_11_hard_stochastic").difficulty == 0.95


def test_a_close_shot_into_an_empty_goal_scores():
    env, step = world("academy_empty_goal_close")
    for seed in range(3):
        _, state = env.reset(jax.random.PRNGKey(seed))
        assert int(state.owner) == -1  # the ball starts loose at the attacker's feet
        for t in range(12):
            _, state, reward, terminated, truncated, info = step(
                jax.random.PRNGKey(100 * seed + t), state, jnp.asarray([C.SHOT])
            )
            if bool(terminated):
                break
        assert bool(terminated) and int(info["end_cause"]) == C.SCORED, (seed, t)
        assert float(reward[0]) == 1.0 and float(info["goals_scored"]) == 1.0 and list(state.score) == [1, 0]
        assert float(info["goal_score"]) == 1.0  # scored minus conceded: the BMRL paper's goal score


def test_academy_ends_by_cause():
    env, step = world("academy_3_vs_1_with_keeper")
    _, start = env.reset(jax.random.PRNGKey(0))
    idle = jnp.zeros((3,), jnp.int32)
    key = jax.random.PRNGKey(1)

    def end(state):
        _, new, reward, terminated, truncated, info = step(key, state, idle)
        assert float(info["goal_score"]) == float(info["goals_scored"]) - float(info["goals_conceded"])
        return bool(terminated), bool(truncated), int(info["end_cause"]), float(reward[0])

    # Over the side line, far from every player.
    assert end(free_ball(start, [0.0, 0.415, 0.0], [0.0, 0.02, 0.0])) == (True, False, C.OUT_OF_PLAY, 0.0)
    # Over the goal line beside the post.
    assert end(free_ball(start, [0.99, 0.2, 0.0], [0.03, 0.0, 0.0])) == (True, False, C.OUT_OF_PLAY, 0.0)
    # Over the bar is not a goal.
    assert end(free_ball(start, [0.99, 0.0, 0.06], [0.03, 0.0, 0.0]))[2] == C.OUT_OF_PLAY
    # Into the left goal, its keeper away: conceded.
    away = start.replace(pos=start.pos.at[0].set(jnp.asarray([-0.5, 0.3])))
    assert end(free_ball(away, [-0.98, 0.0, 0.0], [-0.05, 0.0, 0.0], 1)) == (True, False, C.CONCEDED, -1.0)
    # A slow loose ball at the right centre back's feet: the defence wins it.
    back = np.asarray(env.teams.home[5])
    assert end(free_ball(start, [*back, 0.0], [0.0, 0.0, 0.0])) == (True, False, C.POSSESSION_LOST, 0.0)
    # The limit truncates.
    assert end(start.replace(step=jnp.asarray(399, jnp.int32))) == (False, True, C.TIME_LIMIT, 0.0)


def test_restarts_of_a_full_game():
    env, step = world("5_vs_5")
    assert not env.spec.terminates
    _, start = env.reset(jax.random.PRNGKey(0))
    assert int(start.game_mode) == C.NORMAL and int(start.owner) == -1  # GRF's first observation
    idle = jnp.zeros((env.spec.num_agents,), jnp.int32)
    key = jax.random.PRNGKey(2)
    keeper = int(np.flatnonzero((env.teams.team == 1) & (env.teams.role == C.GK))[0])
    team = env.teams.team

    def after(state):
        _, new, reward, terminated, truncated, _ = step(key, state, idle)
        assert not bool(terminated)
        return new, float(reward[0])

    # A goal: the right team kicks off from the centre, everyone back in formation.
    scored = start.replace(pos=start.pos.at[keeper].set(jnp.asarray([0.8, 0.3])))
    new, reward = after(free_ball(scored, [0.98, 0.0, 0.0], [0.05, 0.0, 0.0]))
    assert reward == 1.0 and list(new.score) == [1, 0] and int(new.game_mode) == C.KICK_OFF
    assert team[int(new.owner)] == 1 and np.allclose(new.ball_pos, 0.0)
    np.testing.assert_allclose(new.pos[keeper], env.teams.home[keeper])
    # Over the right goal line off an attacker: the right keeper's goal kick.
    new, _ = after(free_ball(start, [0.98, 0.2, 0.0], [0.05, 0.0, 0.0], last_touch=0))
    assert int(new.game_mode) == C.GOAL_KICK and int(new.owner) == keeper
    np.testing.assert_allclose(new.ball_pos, [1.0 - 5.5 / 52.5, 0.0, 0.0], atol=1e-6)
    # ... off a defender: the left team's corner.
    corner, _ = after(free_ball(start, [0.98, 0.2, 0.0], [0.05, 0.0, 0.0], last_touch=1))
    assert int(corner.game_mode) == C.CORNER and team[int(corner.owner)] == 0
    np.testing.assert_allclose(corner.ball_pos, [0.995, 0.415, 0.0], atol=1e-6)
    # Over the side line off the left team: the right team's throw-in where it went out.
    new, _ = after(free_ball(start, [0.3, -0.41, 0.0], [0.0, -0.02, 0.0], last_touch=0))
    assert int(new.game_mode) == C.THROW_IN and team[int(new.owner)] == 1
    np.testing.assert_allclose(new.ball_pos[:2], [0.3, -0.415], atol=1e-6)
    # A taker who waits is made to play it: normal play within the restart timeout.
    state = corner
    for _ in range(C.RESTART_TIMEOUT + 2):
        state, _ = after(state)
        if int(state.game_mode) == C.NORMAL:
            break
    assert int(state.game_mode) == C.NORMAL and int(state.owner) != int(corner.owner)


def test_checkpoint_reward_follows_grf():
    env = marlax.make("football-v0", scenario="academy_empty_goal_close", rewards="scoring,checkpoints")
    assert not env.spec.shared_reward
    _, state = env.reset(jax.random.PRNGKey(0))
    # The attacker has the ball 0.5 from goal: 6 zones reached.
    state = state.replace(ball_pos=jnp.asarray([0.5, 0.0, 0.0]), owner=jnp.asarray(1, jnp.int32))
    reward, collected = env._checkpoint_reward(state, jnp.asarray(False))
    np.testing.assert_allclose(reward, [0.6], atol=1e-6)
    assert list(collected) == [6]
    reward, collected = env._checkpoint_reward(state.replace(checkpoints=collected), jnp.asarray(True))
    np.testing.assert_allclose(reward, [0.4], atol=1e-6)  # the zones left, on scoring
    assert list(collected) == [10]


def test_the_script_plays_the_left_team_under_vmap():
    env, _ = world(SMALL["scenario"], max_steps=SMALL["max_steps"])

    def episode(key):
        _, state = env.reset(key)

        def body(state, key):
            k_act, k_step = jax.random.split(key)
            _, state, reward, terminated, truncated, _ = env.step(
                k_step, state, env.agent_script(k_act, state)
            )
            return state, reward[0]

        _, rewards = jax.lax.scan(body, state, jax.random.split(key, 5))
        return rewards

    rewards = jax.jit(jax.vmap(episode))(jax.random.split(jax.random.PRNGKey(0), 2))
    assert rewards.shape == (2, 5) and np.all(np.isfinite(rewards))


def test_bad_options_are_one_line_errors():
    cases = [
        ({"scenario": "academy_3_vs_2"}, "unknown scenario"),
        ({"scenario": "academy_3_vs_1_with_keeper", "controlled": 5}, "controlled must be in 1..4"),
        ({"rewards": "checkpoints"}, "rewards must be one of"),
        ({"difficulty": 2.0}, "difficulty must be in"),
    ]
    for options, message in cases:
        with pytest.raises(MarlaxError, match=message) as error:
            marlax.make("football-v0", **options)
        assert "\n" not in str(error.value)


def test_render_draws_the_pitch():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    env = marlax.make("football-v0", scenario="academy_3_vs_1_with_keeper")
    _, state = env.reset(jax.random.PRNGKey(0))
    fig, ax = plt.subplots()
    env.render(state, ax)
    assert len(ax.patches) >= 7 and "0-0" in ax.get_title()
    plt.close(fig)
