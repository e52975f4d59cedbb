"""PPO under the curriculum: metrics, evaluation from the world's own resets, exact resume; worlds
without the curriculum's hooks refuse in one line."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import marlax
import marlax.policy
from marlax.cli import main
from marlax.curriculum import demos
from marlax.curriculum.learner import CurriculumLearner, build_learner
from marlax.errors import MarlaxError
from marlax.experiment import runner
from marlax.experiment.rundir import METRICS, RunDir
from tests.curriculum.conftest import TINY_ID, TINY_OPTIONS
from tests.experiment.tiny import TINY

WORLD = [f"env.id={TINY_ID}", "env.options={size: 5, num_food: 1, max_steps: 10}"]


def curriculum(demos_file):
    return [*WORLD, f"curriculum.demos={demos_file}", "curriculum.min_episodes=4", "curriculum.threshold=0.3"]


# The run records its own demonstrations: the conftest file's 8 episodes of the script, from seed 0.
BY_SCRIPT = [*WORLD, "curriculum.demos=script", "curriculum.episodes=8", "curriculum.min_episodes=4"]
BY_SCRIPT += ["curriculum.threshold=0.3"]


def train(tmp_path, name, overrides, **kwargs):
    config, preset = runner.resolve(None, TINY + overrides, seeds=1)
    run = RunDir(tmp_path / name)
    return run, runner.train(config, run, preset, progress=False, log=lambda _: None, **kwargs)


def test_ppo_under_the_curriculum_logs_its_metrics_and_resumes_exactly(tmp_path, demos_file):
    full, summary = train(tmp_path, "full", curriculum(demos_file))
    rows = full.read_rows(METRICS)
    assert {"curriculum_level", "forward_share", "dist2goal", "backward_success"} <= set(rows[0])
    first = [r for r in rows if r["update"] == "1"]
    assert all(0.0 <= float(r["forward_share"]) <= 1.0 for r in first)
    assert all(float(r["dist2goal"]) >= 0.0 for r in first)
    assert all(float(r["curriculum_level"]) >= 0 for r in rows)
    assert math.isfinite(summary["eval_return_mean"])
    # Interrupted and resumed, with the demonstrations recorded by the run itself (the same
    # episodes as the file's): the metrics are the uninterrupted run's, byte for byte.
    part, partial = train(tmp_path, "part", BY_SCRIPT, stop_after_chunks=1)
    assert not partial["finished"]
    config, preset = runner.resolve(None, TINY + BY_SCRIPT, seeds=1)
    resumed = runner.train(config, part, preset, progress=False, log=lambda _: None)
    assert resumed["finished"]
    assert (full.path / METRICS).read_text() == (part.path / METRICS).read_text()
    assert resumed["eval_return_mean"] == summary["eval_return_mean"]
    # The trained run records demonstrations (``--by RUN``): greedily, each recorded action is the
    # loaded policy's most likely action at the recorded state.
    out = tmp_path / "by_run.npz"
    args = ["demos", "record", TINY_ID, "--by", str(full.path), "--episodes", "3", "--greedy"]
    assert main([*args, "--out", str(out)]) == 0
    env = marlax.make(TINY_ID, **TINY_OPTIONS)
    recorded = demos.load(out, TINY_ID, TINY_OPTIONS, env)
    assert recorded.by == f"run:{full.path}" and recorded.num_episodes == 3
    loaded = marlax.policy.load(full.path)
    params = loaded.seed(0)
    first = jax.tree_util.tree_map(lambda leaf: leaf[:, 0], recorded.states)  # every episode's first state
    obs = jax.vmap(env.observe)(first)
    apply = lambda o, s: loaded.policy.apply(params, o, state=env.global_state(s)).logits  # noqa: E731
    logits = jax.vmap(apply)(obs, first)
    mask = jax.vmap(env.action_mask)(first)
    greedy = np.asarray(jnp.argmax(jnp.where(mask, logits, -jnp.inf), axis=-1))
    np.testing.assert_array_equal(recorded.actions[:, 0], greedy)


def test_the_learner_evaluates_in_the_world_and_keeps_its_state_in_the_environment_state(demos_file):
    config, _ = runner.resolve(None, TINY + curriculum(demos_file), seeds=1)
    env = marlax.make(TINY_ID, **TINY_OPTIONS)
    learner = build_learner(config, env)
    assert isinstance(learner, CurriculumLearner) and learner.env is env
    assert learner.policy is learner.inner.policy
    off, _ = runner.resolve(None, [*TINY, *WORLD], seeds=1)
    assert not isinstance(build_learner(off, env), CurriculumLearner)


@pytest.mark.parametrize("env_id", ["rware-v0", "coverage-v0"])
def test_a_world_without_a_distance_to_its_goal_refuses_the_curriculum(demos_file, env_id):
    config, _ = runner.resolve(None, [*TINY, f"env.id={env_id}", f"curriculum.demos={demos_file}"], seeds=1)
    with pytest.raises(MarlaxError, match=rf"^{env_id} offers no curriculum: it defines no distance") as err:
        build_learner(config, marlax.make(env_id))
    assert "\n" not in str(err.value)
