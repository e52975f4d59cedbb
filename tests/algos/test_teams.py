"""Scripted agents and teams that learn against each other: the world a team sees, the scripts,
and the teams learner trained, resumed, evaluated and loaded through the runner."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import marlax
import marlax.policy
from marlax.algos import build as build_learner
from marlax.algos.teams import TeamPolicy
from marlax.cli import main
from marlax.envs.scripted import flee_actions
from marlax.errors import MarlaxError
from marlax.experiment import config as cfg
from marlax.experiment import runner
from marlax.experiment.rundir import EVAL, METRICS, RunDir
from tests.cut_back import cut_back, resume

QUIET = dict(progress=False, log=lambda _: None)
TAG = {"num_adversaries": 2, "num_good": 1, "num_obstacles": 0, "max_cycles": 10}


def test_scripted_agents_leave_the_world_and_act_by_their_script():
    world = marlax.make("simple_tag-v4", **TAG)
    view = marlax.make("simple_tag-v4", **TAG, scripted=[2], script="flee")
    assert view.spec.num_agents == 2 and view.spec.agent_types == (0, 0)
    assert view.spec.obs_sizes == world.spec.obs_sizes[:2] and view.spec.state_dim == world.spec.state_dim
    key = jax.random.PRNGKey(3)
    obs, state = view.reset(key)
    full_obs, full_state = world.reset(key)
    np.testing.assert_array_equal(obs, full_obs[:2, : view.spec.obs_dim])
    mine = jnp.asarray([1, 4], jnp.int32)
    # The prey's action is the flee script's: away from the nearest predator (here: a discrete move).
    prey = flee_actions(world, world.entities(full_state))[2]
    pos = np.asarray(full_state.pos)
    nearest = pos[np.argmin(np.linalg.norm(pos[:2] - pos[2], axis=1))]
    move = {1: (-1, 0), 2: (1, 0), 3: (0, -1), 4: (0, 1)}[int(prey)]
    assert np.dot(move, pos[2] - nearest) > 0
    step_key = jax.random.PRNGKey(4)
    obs2, state2, reward, *_ = jax.jit(view.step)(step_key, state, mine)
    env_key = jax.random.split(step_key)[1]
    want = world.step(env_key, full_state, jnp.asarray([1, 4, int(prey)], jnp.int32))
    np.testing.assert_allclose(obs2, want[0][:2, : view.spec.obs_dim], atol=1e-6)
    np.testing.assert_allclose(reward, want[2][:2], atol=1e-6)


def test_random_script_is_uniform_over_the_valid_actions():
    view = marlax.make("simple_tag-v4", **TAG, scripted=[2])
    obs, state = view.reset(jax.random.PRNGKey(0))
    calls = jax.vmap(lambda k: view.others(k, state.obs, view.env.action_mask(state.inner), None)[2])
    counts = np.bincount(np.asarray(calls(jax.random.split(jax.random.PRNGKey(1), 5000))), minlength=5)
    assert counts.min() > 850 and counts.max() < 1150, counts


@pytest.mark.parametrize(
    "options, message",
    [
        ({"scripted": [3]}, "agent 3 does not exist"),
        ({"scripted": [0, 1, 2]}, "leaves nobody"),
        ({"scripted": [2], "script": "chase"}, "unknown script 'chase'"),
        ({"script": "flee"}, "scripted names no agent"),
    ],
)
def test_bad_scripted_options_are_one_line_errors(options, message):
    with pytest.raises(MarlaxError, match=message):
        marlax.make("simple_tag-v4", **TAG, **options)


def test_three_teams_train_resume_evaluate_and_load(tmp_path):
    # Two learning teams (PPO predators, an A2C prey) and a scripted one (a fleeing prey) in one program.
    ppo = {"name": "ppo", "num_envs": 2, "num_steps": 2, "update_epochs": 1, "num_minibatches": 1}
    a2c = {"name": "a2c", "num_envs": 4, "num_steps": 5, "lr": 1e-3}
    config = cfg.from_dict(
        {
            "env": {"id": "simple_tag-v4", "options": {**TAG, "num_good": 2, "force_actions": True}},
            "algo": {
                "name": "teams",
                "teams": [
                    {"name": "predators", "type": 0, "algo": ppo},
                    {"name": "prey", "agents": [2], "algo": a2c},
                    {"name": "fleeing", "agents": [3], "script": "flee"},
                ],
            },
            "network": {"actor_hidden": [8], "critic_hidden": [8]},
            "train": {"total_steps": 240, "chunk_updates": 5, "eval_episodes": 4, "seeds": 1},
        }
    )
    assert config.algo.batch_steps == 4 + 20 and config.num_updates == 10
    full = RunDir(tmp_path / "full")
    runner.train(config, full, **QUIET)
    # Resumed from its first chunk's checkpoint (a copy cut back to it: tests/cut_back.py), the run
    # trains the same second chunk.
    part = cut_back(full, tmp_path / "part", 5)
    resume(config, part, 5)
    assert (full.path / METRICS).read_text() == (part.path / METRICS).read_text()

    last = full.read_rows(METRICS)[-1]
    # Each learning team collects its own steps per update; env_steps counts them all.
    assert int(last["predators_env_steps"]) == 4 * 10 and int(last["prey_env_steps"]) == 20 * 10
    assert int(last["env_steps"]) == 24 * 10
    assert float(last["predators_grad_norm"]) > 0 and float(last["prey_grad_norm"]) > 0
    assert not any(k.startswith("fleeing_") for k in last)

    # Evaluation plays the whole world; each team's return is a column, summing to the return.
    for row in full.read_rows(EVAL):
        total = sum(float(row[f"return_{team}"]) for team in ("predators", "prey", "fleeing"))
        assert total == pytest.approx(float(row["return_mean"]), rel=1e-4, abs=1e-3)

    loaded = marlax.policy.load(full.path)
    assert isinstance(loaded.policy, TeamPolicy) and loaded.env.spec.num_agents == 4
    obs, state = loaded.env.reset(jax.random.PRNGKey(0))
    entities = loaded.env.entities(state)
    actor = loaded.seed(0)["actor"]
    carry = loaded.policy.initial_carry()
    action, _ = loaded.policy.act(actor, jax.random.PRNGKey(1), obs, None, carry, True, True, entities)
    assert action.shape == (4, 2)
    # Each team acts with its own policy on its own rows; the scripted one flees.
    prey = loaded.policy.teams[1]
    own = prey.policy.greedy(actor[1], obs[2:3, : prey.obs_dim], None)
    np.testing.assert_allclose(action[2:3], np.clip(own, -1, 1), atol=1e-6)
    np.testing.assert_allclose(action[3], flee_actions(loaded.env, entities)[3], atol=1e-6)


def test_each_team_learner_decides_what_its_checkpoints_hold():
    """An off-policy team without its buffer in checkpoints (its own hook) beside an on-policy one."""
    sac = {"name": "sac", "num_envs": 2, "batch_size": 4, "learning_starts": 4, "buffer_size": 8}
    config = cfg.from_dict(
        {
            "env": {"id": "simple_tag-v4", "options": {**TAG, "force_actions": True}},
            "algo": {
                "name": "teams",
                "teams": [
                    {"name": "predators", "type": 0, "algo": {**sac, "checkpoint_buffer": False}},
                    {"name": "prey", "type": 1, "algo": {"name": "a2c", "num_envs": 2, "num_steps": 2}},
                ],
            },
            "network": {"actor_hidden": [4], "critic_hidden": [4]},
            "train": {"total_steps": 96},
        }
    )
    learner = build_learner(config, marlax.make(config.env.id, **config.env.options))
    state = jax.eval_shape(learner.init, jax.random.PRNGKey(0))
    saved = learner.checkpointed(state)
    assert saved.teams[0].buffer is None and state.teams[0].buffer is not None
    assert saved.teams[1] is state.teams[1]
    again = learner.resumed(saved, state)
    assert again.teams[0].buffer is state.teams[0].buffer
    assert learner.metric_names[:2] == ("env_steps", "episode_return")
    assert {"predators_critic_loss", "prey_policy_loss"} <= set(learner.metric_names)


@pytest.mark.parametrize(
    "teams, message",
    [
        ([{"type": 0, "algo": {"name": "ppo"}}], "at least two teams"),
        ([{"type": 0, "script": "random"}, {"type": 1, "script": "flee"}], "at least one team must learn"),
        ([{"type": 0, "algo": {"name": "ppo"}}, {"type": 1, "script": "flee", "algo": {}}], "learns nothing"),
        ([{"agents": [0], "type": 0, "algo": {}}, {"type": 1, "script": "flee"}], "exactly one of agents"),
        ([{"type": 0, "algo": {"name": "teams"}}, {"type": 1, "script": "flee"}], "cannot itself"),
        ([{"type": 0, "algo": {"name": "ppo", "clip": 1}}, {"type": 1, "script": "flee"}], "clip"),
        ([{"type": 0, "colour": 1}, {"type": 1, "script": "flee"}], "no key 'colour'"),
    ],
)
def test_bad_teams_are_one_line_errors(teams, message):
    with pytest.raises(MarlaxError, match=message):
        cfg.from_dict({"algo": {"name": "teams", "teams": teams}})


def test_teams_must_cover_every_agent_once(tmp_path, capsys):
    overlap = "algo.teams=[{type: 0, algo: {name: ppo}}, {agents: [3, 4, 5], script: random}]"
    assert main(["train", "sac_tracking_teams", "--run-dir", str(tmp_path / "a"), "--set", overlap]) == 2
    assert "agent 3 is in two teams" in capsys.readouterr().err
    assert not (tmp_path / "a").exists()  # the error leaves no run behind to resume
    missing = "algo.teams=[{type: 0, algo: {name: ppo}}, {agents: [4], script: random}]"
    assert main(["train", "sac_tracking_teams", "--run-dir", str(tmp_path / "b"), "--set", missing]) == 2
    assert "agent 5 is in no team" in capsys.readouterr().err
