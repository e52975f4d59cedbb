"""football-v0's backward-curriculum hooks: ``distance_to_goal``, ``start_from`` and the ``builtin``
demonstration script. The stepping tests share tests/envs/football/test_football.py's compiled
steps (its module-level ``world``), so they compile nothing new."""

import jax
import jax.numpy as jnp
import numpy as np

import marlax
from marlax.cli import main
from marlax.curriculum import demos
from marlax.envs.football import constants as C
from tests.envs.football.test_football import free_ball, world


def test_distance_is_the_ball_to_goal_distance_until_a_goal_then_zero():
    env, step = world("academy_empty_goal_close")
    assert env.goal_tolerance == 0.0 and env.demo_script == "builtin"
    _, state = env.reset(jax.random.PRNGKey(0))
    loose = free_ball(state, [0.4, -0.3, 0.1], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(float(env.distance_to_goal(loose)), np.hypot(0.6, 0.3), rtol=1e-6)
    assert float(env.distance_to_goal(state)) > 0
    for t in range(12):  # the shot of test_football's close-shot test
        _, state, _, terminated, _, info = step(jax.random.PRNGKey(t), state, jnp.asarray([C.SHOT]))
        if bool(terminated):
            break
    assert int(info["end_cause"]) == C.SCORED
    assert float(env.distance_to_goal(state)) == 0.0


def test_start_from_sets_step_zero_and_observes_the_state():
    env, step = world("academy_3_vs_1_with_keeper")
    _, state = env.reset(jax.random.PRNGKey(0))
    moved = free_ball(state, [0.7, 0.1, 0.0], [0.01, 0.0, 0.0]).replace(
        step=jnp.asarray(17, jnp.int32), score=jnp.asarray([1, 0], jnp.int32)
    )
    obs, started = env.start_from(moved)
    assert int(started.step) == 0 and list(np.asarray(started.score)) == [0, 0]
    np.testing.assert_array_equal(np.asarray(obs), np.asarray(env.observe(started)))
    np.testing.assert_allclose(np.asarray(obs)[0, 88:91], [0.7, 0.1, C.BALL_REST_Z])  # on the grass
    np.testing.assert_array_equal(np.asarray(started.pos), np.asarray(moved.pos))
    assert float(env.distance_to_goal(started)) > 0  # a recorded goal does not carry over
    _, after, *_ = step(jax.random.PRNGKey(1), started, jnp.zeros((3,), jnp.int32))
    assert int(after.step) == 1


def test_record_builtin_demos_end_at_zero_when_they_score(tmp_path):
    out = tmp_path / "f.npz"
    argv = ["demos", "record", "football-v0", "--by", "script", "--episodes", "4", "--out", str(out)]
    argv += ["--option", "scenario=academy_empty_goal_close", "--option", "max_steps=8"]
    assert main(argv) == 0
    with np.load(out) as raw:
        final, rewards, length = raw["final_distance"], raw["rewards"], raw["length"]
    assert final.shape == (4,) and (length <= 8).all()
    scored = rewards[:, :, 0].sum(1) > 0  # the scoring reward: +1 on the step of a goal
    assert scored.any()  # the built-in AI scores from the close-shot start
    np.testing.assert_array_equal(final == 0, scored)


def test_a_recording_of_a_full_match_stops_at_its_first_goal():
    """A match plays on after a goal; its demonstration ends on the step that scored."""
    options = {"scenario": "5_vs_5", "difficulty": 0.0, "max_steps": 400}
    env = marlax.make("football-v0", **options)
    recorded = demos.record(env, demos.script_actor(env), 4, jax.random.PRNGKey(0), "football-v0", options)
    scored = recorded.final_distance == 0
    assert scored.any()
    for e in np.flatnonzero(scored):
        end = int(recorded.length[e])
        assert end < 400 and recorded.rewards[e, end - 1, 0] == 1.0  # the scoring reward of the goal
        assert (recorded.rewards[e, end:] == 0).all() and (recorded.distance[e, :end] > 0).all()
