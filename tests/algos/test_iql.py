"""Independent double DQN: learns a small grid task and resumes it exactly, respects action masks."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import marlax.policy
from marlax.algos.iql import QPolicy
from marlax.errors import MarlaxError
from marlax.experiment import config as cfg
from marlax.experiment import runner
from marlax.experiment.rundir import METRICS, RunDir
from tests.cut_back import cut_back, resume
from tests.xla_flags import OPTIMISED

QUIET = dict(progress=False, log=lambda _: None)
GRID = [
    "env.id=lbf-v0",
    "env.options.size=5",
    "env.options.num_food=1",
    "env.options.max_steps=25",
]
TINY = [
    "algo.name=iql",
    "algo.num_envs=4",
    "algo.num_steps=2",
    "algo.batch_size=16",
    "algo.learning_starts=16",
    "algo.buffer_size=256",
    "algo.target_update_interval=3",
    "network.actor_hidden=[8]",
    "network.critic_hidden=[8]",
    "train.total_steps=128",
    "train.chunk_updates=4",
    "train.eval_episodes=2",
]


def config_of(overrides: list[str], seeds: int = 1) -> cfg.Config:
    """The config of ``overrides`` over the defaults (no preset: presets set PPO's fields)."""
    data: dict = {"train": {"seeds": seeds}}
    for text in overrides:
        data = cfg.merge(data, cfg.parse_override(text))
    return cfg.from_dict(data)


def test_iql_learns_a_small_foraging_grid(tmp_path):
    config = config_of(
        [
            *GRID,
            "algo.name=iql",
            "algo.num_envs=16",
            "algo.gradient_steps=1",
            "algo.batch_size=128",
            "algo.lr=1e-3",
            "algo.gamma=0.9",
            "train.total_steps=40000",
            "train.chunk_updates=1250",
            "train.eval_episodes=64",
            "train.eval_greedy=true",
            OPTIMISED,
        ]
    )
    run = RunDir(tmp_path / "run")
    summary = runner.train(config, run, **QUIET)
    # The same evaluator, episodes and keys for both; the greedy Q-policy against uniform random.
    assert summary["eval_return_mean"] > summary["random_return_mean"] + 0.3, summary
    # Epsilon fell linearly from 1 to 0.05 over the first half of training and stayed there.
    epsilon = np.array([float(r["epsilon"]) for r in run.read_rows(METRICS)])
    half = config.num_updates // 2
    assert epsilon[0] == 1.0 and np.all(np.diff(epsilon[: half + 1]) < 0)
    np.testing.assert_allclose(epsilon[half:], 0.05, rtol=1e-5)
    loaded = marlax.policy.load(run.path)
    assert isinstance(loaded.policy, QPolicy)

    # Resumed from the checkpoint after its first chunk, the same run is the same run (one compilation:
    # the programs above come from the cache). A copy of the run cut back to that checkpoint trains
    # only the second chunk again (tests/cut_back.py), not the whole run.
    rows = run.read_rows(METRICS)
    part = cut_back(run, tmp_path / "part", config.chunk_updates)
    resume(config, part, config.chunk_updates)
    assert (run.path / METRICS).read_text() == (part.path / METRICS).read_text()
    starts = config.algo.learning_starts // config.algo.batch_steps  # updates before the first step
    assert float(rows[starts - 1]["q_loss"]) == 0.0 < float(rows[-1]["q_loss"])


def test_epsilon_greedy_respects_action_masks():
    policy = marlax.policy.from_config(config_of([*GRID, *TINY]))[0]
    q = jnp.array([[5.0, 1.0, 2.0], [0.0, 9.0, 3.0]])  # [N=2, A=3]
    mask = jnp.array([[False, True, True], [True, False, True]])
    np.testing.assert_array_equal(policy.most_likely(q, mask), [2, 2])  # the best available action
    keys = jax.random.split(jax.random.PRNGKey(0), 2000)
    actions = np.asarray(jax.vmap(lambda k: policy.epsilon_greedy(k, q, mask, 1.0))(keys))  # [2000, 2]
    assert not np.any(actions[:, 0] == 0) and not np.any(actions[:, 1] == 1)
    assert set(np.unique(actions[:, 0])) == {1, 2} and set(np.unique(actions[:, 1])) == {0, 2}
    greedy = np.asarray(jax.vmap(lambda k: policy.epsilon_greedy(k, q, mask, 0.0))(keys[:10]))
    np.testing.assert_array_equal(greedy, np.broadcast_to([2, 2], greedy.shape))


def test_iql_refuses_continuous_actions():
    with pytest.raises(MarlaxError, match="algo.name=iql needs discrete actions"):
        runner.compile_learner(
            config_of(["env.id=simple_spread-v3", "env.options.continuous_actions=true", *TINY])
        )
