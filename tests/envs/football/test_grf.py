"""The real Google Research Football behind ``football-v0``'s contract.

The first ``simple115v2`` observation of every scenario GRF ships equals ``football-v0``'s field by
field; GRF's worker batch steps its engines in parallel and restores their snapshots; a
``football-v0`` policy plays in GRF through ``marlax eval --in-reference``'s path. The
``gfootball_installed`` fixture builds GRF first when it is missing (``conftest.py``)."""

import jax
import numpy as np
import pytest

import marlax
from marlax import policy as policies
from marlax.envs.football import scenarios
from marlax.errors import MarlaxError
from marlax.experiment import runner
from marlax.interop import gfootball, reference_eval

IN_GRF = tuple(name for name in scenarios.SCENARIOS if name not in gfootball.NOT_IN_GRF)

FIELDS = {
    "left positions": slice(0, 22),
    "left directions": slice(22, 44),
    "right positions": slice(44, 66),
    "right directions": slice(66, 88),
    "ball position": slice(88, 91),
    "ball direction": slice(91, 94),
    "ball ownership": slice(94, 97),
    "game mode": slice(108, 115),
}
ACTIVE = slice(97, 108)
ATOL = {"left positions": 1e-3, "left directions": 1e-3, "right positions": 1e-3, "right directions": 1e-3}
ATOL["ball direction"] = 0.01
"""Positions and directions agree to 1e-3, the ball, its owner and the game mode to 1e-4; but GRF
drops the ball at a reset, so its first direction has a height change of 0.0062 m a step where
marlax's ball lies still (the only difference in those fields, in every scenario)."""

TEN = [0, 1, 2, 3, 5, 6, 7, 8, 9, 10]
GRF_ACTIVE_AT_RESET = {
    "academy_empty_goal_close": [0],
    "academy_run_to_score_with_keeper": [0],
    "academy_pass_and_shoot_with_keeper": [0, 2],
    "academy_run_pass_and_shoot_with_keeper": [0, 2],
    "academy_3_vs_1_with_keeper": [0, 2, 3],
    "academy_counterattack_easy": TEN,
    "academy_counterattack_hard": TEN,
    "5_vs_5": [1, 2, 3, 4],  # its keeper is not controllable
    "11_vs_11_easy_stochastic": TEN,
    "11_vs_11_hard_stochastic": TEN,
}
"""The players GRF gives its agents at a reset, where they differ from marlax's: GRF moves its
agents between the players by its own rule (its first agent holds the keeper at a reset, where
it can, and the player nearest the ball from the first step on), while each marlax agent keeps
one player, the left outfield players in the file's order (``world.controlled``)."""


@pytest.mark.parametrize("scenario", IN_GRF)
def test_first_observation_of_every_grf_scenario_equals_football_v0(scenario, gfootball_installed):
    world = marlax.make("football-v0", scenario=scenario)
    ours = np.asarray(world.reset(jax.random.PRNGKey(0))[0])
    with gfootball.GRFBatch(scenario, 0, "scoring", 1) as grf:
        theirs = grf.reset([0])[0]
    assert theirs.shape == ours.shape == (world.spec.num_agents, 115)
    for field, part in FIELDS.items():
        np.testing.assert_allclose(
            ours[:, part], theirs[:, part], atol=ATOL.get(field, 1e-4), err_msg=f"{scenario}: {field}"
        )
    assert list(ours[:, ACTIVE].argmax(-1)) == list(world.controlled)
    assert list(theirs[:, ACTIVE].argmax(-1)) == GRF_ACTIVE_AT_RESET[scenario]


def test_grf_batch_steps_in_parallel_and_restores_its_snapshots(gfootball_installed):
    """Two engines in two worker processes; an engine put back into a snapshot plays on from it
    as it did the first time (GRF's academy is stochastic, so only the snapshot's observation and
    the state converter are compared, not later steps)."""
    world = marlax.make("football-v0", scenario="academy_3_vs_1_with_keeper")
    observe = jax.jit(world.observe)
    rng = np.random.default_rng(0)
    with gfootball.GRFBatch("academy_3_vs_1_with_keeper", 0, "scoring", 2, seed=3) as grf:
        first = grf.reset([1, 2])
        assert first.shape == (2, 3, 115)
        for _ in range(5):
            obs, reward, done = grf.step(rng.integers(1, 9, size=(2, 3)))
        assert obs.shape == (2, 3, 115) and reward.shape == (2, 3) and done.shape == (2,)
        snapshot, at_snapshot = grf.get_state(0), obs[0].copy()
        # The converter: marlax's world observes GRF's state as GRF does.
        state = gfootball.state_from_raw(grf.raw[0], world.teams, world.limit)
        np.testing.assert_allclose(np.asarray(observe(state)), at_snapshot, atol=1e-5)
        assert int(state.step) == 5
        for _ in range(3):
            grf.step(np.full((2, 3), 5), alive=np.array([True, False]))
        restored = grf.set_state(0, snapshot)
        np.testing.assert_allclose(restored, at_snapshot, atol=1e-6)


def test_a_football_policy_plays_in_grf_through_eval_in_reference(gfootball_installed):
    """A ``football-v0`` policy (fixed parameters standing in for a checkpoint) played greedily in
    GRF: the converter's check at each reset passes and every episode ends within the limit with a
    score reward in [-1, 1]."""
    config, name = runner.resolve(
        None,
        [
            "env.id=football-v0",
            "env.options.scenario=academy_empty_goal_close",
            "network.actor_hidden=[16]",
            "network.critic_hidden=[16]",
        ],
        seeds=1,
    )
    policy, env = policies.from_config(config)
    params = jax.vmap(policy.init)(runner.seed_keys(config))
    played = reference_eval.play(config.env.id, env, config.env.options, policy, params, 3, "greedy")
    assert played["length"].shape == (1, 3)
    assert np.all((played["length"] >= 1) & (played["length"] <= env.spec.episode_limit))
    assert np.all(np.abs(played["return"]) <= 1.0)


def test_options_grf_does_not_have_are_one_line_errors():
    world = marlax.make("football-v0", scenario="academy_5_vs_2_with_keeper")
    with pytest.raises(MarlaxError, match="academy_5_vs_2_with_keeper is marlax's own scenario") as err:
        reference_eval.batch("football-v0", world, {"scenario": "academy_5_vs_2_with_keeper"}, 1)
    assert "\n" not in str(err.value)
    shaped = marlax.make("football-v0", shaping=("score",))
    with pytest.raises(MarlaxError, match=r"shaping=\('score',\) has no counterpart in gfootball"):
        reference_eval.batch("football-v0", shaped, {"shaping": ("score",)}, 1)
    with pytest.raises(MarlaxError, match="max_steps=50 has no counterpart"):
        reference_eval.batch("football-v0", world, {"max_steps": 50}, 1)
