"""football-v0's BMRL reward shaping (``football/shaping.py``): each term from a hand-built state,
their sum, shaping off equal to the plain world, and the options' errors.

Every stepped test shares one of two compiled steps: the fully shaped academy_3_vs_1_with_keeper,
built once here, and the plain one of tests/envs/football/test_football.py.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import marlax
from marlax.envs.football import constants as C
from marlax.envs.football import shaping
from marlax.errors import MarlaxError
from tests.envs.football.test_football import world as plain_world  # its compiled plain step, shared

SCENARIO = "academy_3_vs_1_with_keeper"  # left: keeper 0, outfield 1..3 (agents); right: keeper 4, back 5
ALL = ("possession", "score", "out", "passes", "yellow", "position")
N = 3


@functools.cache
def world(terms=ALL):
    """``(env, jitted step)`` built once per set of terms."""
    env = marlax.make("football-v0", scenario=SCENARIO, shaping=list(terms))
    return env, jax.jit(env.step)


def free_ball(state, xyz, vel=(0.0, 0.0, 0.0), last_touch=0):
    return state.replace(
        ball_pos=jnp.asarray(xyz, jnp.float32),
        ball_vel=jnp.asarray(vel, jnp.float32),
        owner=jnp.asarray(-1, jnp.int32),
        last_touch=jnp.asarray(last_touch, jnp.int32),
        game_mode=jnp.asarray(C.NORMAL, jnp.int32),
    )


def shaped(state, actions=None):
    """``(reward [N], info)`` of one shaped step from ``state``; also checks the terms compose."""
    env, step = world()
    actions = jnp.zeros((N,), jnp.int32) if actions is None else actions
    _, new, reward, _, _, info = step(jax.random.PRNGKey(3), state, actions)
    total = sum(float(info[f"shaping_{t}"]) for t in ALL)
    np.testing.assert_allclose(float(reward[0]) * N, total, rtol=1e-5, atol=1e-6)  # the terms sum
    assert np.allclose(reward, reward[0])  # a team reward
    return new, {k: float(v) for k, v in info.items()}


@pytest.fixture(scope="module")
def start():
    """The reset state once the attacker at the ball (player 1) has taken it."""
    env, _ = world()
    state = env.reset(jax.random.PRNGKey(0))[1]
    return state.replace(owner=jnp.asarray(1, jnp.int32), last_touch=jnp.asarray(0, jnp.int32))


def test_possession_gained_and_lost(start):
    mate = np.asarray(world()[0].teams.home[1])
    _, info = shaped(free_ball(start, [*mate, 0.0], last_touch=1))  # a left player takes a right ball
    assert info["shaping_possession"] == pytest.approx(N * 0.02)
    back = np.asarray(world()[0].teams.home[5])
    _, info = shaped(free_ball(start, [*back, 0.0], last_touch=0))  # the right back takes ours
    assert info["shaping_possession"] == pytest.approx(-N * 0.01)
    _, info = shaped(start)  # the carrier keeps it
    assert info["shaping_possession"] == 0.0


def test_a_goal_scores_five_and_the_plain_score_stays_a_metric(start):
    away = start.replace(pos=start.pos.at[4].set(jnp.asarray([0.5, 0.3])))  # the right keeper away
    _, info = shaped(free_ball(away, [0.98, 0.0, 0.0], [0.05, 0.0, 0.0]))
    assert info["shaping_score"] == pytest.approx(N * 5.0)
    assert info["unshaped_reward"] == pytest.approx(N * 1.0) and info["goals_scored"] == 1.0


def test_out_of_play_costs_the_team_that_sent_it(start):
    ours = free_ball(start, [0.0, 0.415, 0.0], [0.0, 0.02, 0.0], last_touch=0)
    _, info = shaped(ours)
    assert info["shaping_out"] == pytest.approx(-N * 0.02) and info["out_of_play"] == 1.0
    _, info = shaped(ours.replace(last_touch=jnp.asarray(1, jnp.int32)))
    assert info["shaping_out"] == 0.0


def test_completed_forward_and_backward_passes(start):
    receiver = np.asarray(world()[0].teams.home[2])  # (0.7, 0.2)
    ball = free_ball(start, [*receiver, 0.0], last_touch=0)
    forward = ball.replace(passer=jnp.asarray(1, jnp.int32), pass_x=jnp.asarray(0.6, jnp.float32))
    new, info = shaped(forward)
    assert info["shaping_passes"] == pytest.approx(N * 0.2) and info["shaping_possession"] == 0.0
    assert int(new.owner) == 2 and int(new.passer) == -1
    _, info = shaped(forward.replace(pass_x=jnp.asarray(0.8, jnp.float32)))
    assert info["shaping_passes"] == pytest.approx(N * 0.05)
    _, info = shaped(ball)  # no pass in flight: a free ball taken is no pass
    assert info["shaping_passes"] == 0.0
    # A short pass is tracked from the kick: its passer and where it left.
    new, info = shaped(start, jnp.asarray([C.SHORT_PASS, 0, 0], jnp.int32))
    assert int(new.owner) == -1 and int(new.passer) == 1 and info["shaping_passes"] == 0.0
    assert float(new.pass_x) == pytest.approx(float(start.ball_pos[0]))


def test_ball_position_zones(start):
    cases = [
        ((0.8, 0.0), 0.002),  # the opponent's box
        ((-0.8, 0.1), -0.002),  # ours
        ((0.6, 0.0), 0.001),  # near the opponent goal, outside the box
        ((0.8, 0.41), 0.001),  # beside the box
        ((-0.6, -0.2), -0.001),
        ((0.2, 0.1), 0.0),  # near the half line
        ((-0.45, 0.0), 0.0),
    ]
    coef = dict(shaping.COEFFICIENTS)
    team = jnp.asarray(world()[0].teams.team)
    for (x, y), expected in cases:
        after = start.replace(ball_pos=jnp.asarray([x, y, 0.0], jnp.float32))
        none = jnp.asarray(-1)
        value = shaping.terms(("position",), coef, team, start, start, after, none, 0, False, False)
        assert float(value["position"]) == pytest.approx(expected), (x, y)
    _, info = shaped(free_ball(start, [0.2, 0.1, 0.0], last_touch=0))  # stepped: near the half line
    assert info["shaping_position"] == 0.0 and info["shaping_yellow"] == 0.0


def test_shaping_off_is_the_plain_world(start):
    _, step = plain_world(SCENARIO)
    _, shaped_step = world()
    key, actions = jax.random.PRNGKey(5), jnp.asarray([C.SHORT_PASS, 5, 0], jnp.int32)
    obs, new, reward, term, trunc, info = step(key, start, actions)
    assert not any(k.startswith("shaping_") or k == "unshaped_reward" for k in info)
    assert float(reward[0]) == 0.0
    s_obs, s_new, s_reward, s_term, s_trunc, s_info = shaped_step(key, start, actions)
    np.testing.assert_array_equal(obs, s_obs)
    assert bool(term) == bool(s_term) and bool(trunc) == bool(s_trunc)
    for a, b in zip(jax.tree_util.tree_leaves(new), jax.tree_util.tree_leaves(s_new), strict=True):
        np.testing.assert_array_equal(a, b)
    assert float(s_info["unshaped_reward"]) == float(jnp.sum(reward))
    assert all(np.asarray(info[k]) == np.asarray(s_info[k]) for k in info)


def test_metric_kinds_and_option_docs():
    kinds = marlax.envs.core.metric_kinds("football-v0")
    assert all(kinds[f"shaping_{t}"] == "total" for t in ALL) and kinds["unshaped_reward"] == "total"
    docs = marlax.envs.core.option_docs("football-v0")
    assert all(name in docs for name in ("shaping", *shaping.COEFFICIENTS))


def test_bad_shaping_options_are_one_line_errors():
    cases = [
        ({"shaping": ["possesion"]}, "unknown shaping term 'possesion'"),
        ({"shaping": ["score", "score"]}, "names a term twice"),
        ({"shaping": ["passes"], "pass_forward": -0.2}, "pass_forward must be non-negative"),
        ({"box_reward": -1.0}, "box_reward must be non-negative"),
    ]
    for options, message in cases:
        with pytest.raises(MarlaxError, match=message) as error:
            marlax.make("football-v0", scenario=SCENARIO, **options)
        assert "\n" not in str(error.value)
