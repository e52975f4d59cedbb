"""Demonstrations: the file round trip, what it stores, and one-line errors for the wrong world."""

import jax
import numpy as np
import pytest

import marlax
from marlax.cli import main
from marlax.curriculum import demos
from marlax.errors import MarlaxError
from tests.curriculum.conftest import OPTION_ARGS, TINY_ID, TINY_OPTIONS


def at(states, e, t):
    return jax.tree_util.tree_map(lambda x: x[e, t], states)


def test_record_and_load_round_trip(demos_file, tiny_env, tmp_path):
    loaded = demos.load(demos_file, TINY_ID, TINY_OPTIONS, tiny_env)
    assert loaded.env_id == TINY_ID and loaded.by == "script:collect" and loaded.version
    assert loaded.num_episodes == 8 and loaded.limit == 10
    assert loaded.states.player_pos.shape == (8, 10, 2, 2) and loaded.actions.shape == (8, 10, 2)
    assert ((loaded.length >= 1) & (loaded.length <= 10)).all()
    # Each stored distance is the world's own, and recorded actions replay the recorded states.
    step = jax.jit(tiny_env.step)
    distance = jax.jit(tiny_env.distance_to_goal)
    for e in range(2):
        for t in range(int(loaded.length[e]) - 1):
            state, after = at(loaded.states, e, t), at(loaded.states, e, t + 1)
            assert float(distance(state)) == pytest.approx(float(loaded.distance[e, t]))
            _, new, *_ = step(jax.random.PRNGKey(0), state, loaded.actions[e, t])
            np.testing.assert_array_equal(new.player_pos, after.player_pos)
            np.testing.assert_array_equal(new.food_level, after.food_level)
    # The scripted collector solves most of these small episodes, and a solved one ends at the goal.
    assert (loaded.final_distance == 0).mean() >= 0.5
    # Saving what was loaded gives the same file contents back.
    again = demos.load(demos.save(loaded, tmp_path / "copy.npz"), TINY_ID, TINY_OPTIONS, tiny_env)
    assert (again.env_id, again.options, again.by) == (loaded.env_id, loaded.options, loaded.by)
    for name in ("states", "actions", "rewards", "distance", "final_distance", "length"):
        for a, b in zip(*(jax.tree_util.tree_leaves(getattr(d, name)) for d in (loaded, again)), strict=True):
            np.testing.assert_array_equal(a, b)


def test_loading_for_another_world_or_options_is_a_one_line_error(demos_file, tiny_env):
    with pytest.raises(MarlaxError, match=r"holds demonstrations of lbf-v0, not of simple_spread-v3$"):
        demos.load(demos_file, "simple_spread-v3", {}, marlax.make("simple_spread-v3"))
    other = {**TINY_OPTIONS, "num_food": 2}
    with pytest.raises(MarlaxError, match=r"was recorded with options .*; record it again$") as err:
        demos.load(demos_file, TINY_ID, other, marlax.make(TINY_ID, **other))
    assert "\n" not in str(err.value)
    # Options that build the same world (defaults spelled out) are the same options.
    same = {**TINY_OPTIONS, "sight": 0, "force_coop": False}
    assert demos.load(demos_file, TINY_ID, same, tiny_env).num_episodes == 8
    with pytest.raises(MarlaxError, match=r"does not exist"):
        demos.load("/nonexistent/demos.npz", TINY_ID, TINY_OPTIONS, tiny_env)


@pytest.mark.parametrize(
    "args, message",
    [
        (["lbf-v9", "--by", "script"], r"neither an environment id nor a preset.*lbf-v0"),
        (["lbf-v0", "--by", "nowhere"], r"--by must be 'script' or a run directory"),
        (["lbf-v0", "--by", "script", "--option", "size=big"], r"lbf-v0 option size"),
        (["lbf-v0", "--by", "script", "--option", "colour=3"], r"unknown option 'colour'"),
        (["coverage-v0", "--by", "script"], r"coverage-v0 has no demonstration script"),
        (["lbf-v0", "--by", "script", "--episodes", "0"], r"episodes"),
        (["lbf-v0", "--out", "x.npz"], r"--by"),
    ],
    ids=["unknown-world", "bad-by", "bad-value", "bad-option", "no-script", "no-episodes", "missing-by"],
)
def test_demos_record_exits_2_with_one_line_on_bad_input(capsys, tmp_path, args, message):
    if "--out" not in args:
        args = [*args, "--out", str(tmp_path / "d.npz")]
    assert main(["demos", "record", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ")
    assert __import__("re").search(message, err), err


def test_demos_record_refuses_a_missing_folder(capsys, tmp_path):
    out = tmp_path / "missing" / "d.npz"
    args = ["demos", "record", TINY_ID, "--by", "script", "--episodes", "1", "--out", str(out), *OPTION_ARGS]
    assert main(args) == 2
    assert "does not exist" in capsys.readouterr().err
