"""Small learning tests with fixed seeds: trained policies must clearly beat uniform random actions."""

import pytest

from marlax.experiment import runner
from marlax.experiment.rundir import RunDir
from tests.xla_flags import OPTIMISED

FAST = ["train.total_steps=81920", "train.eval_episodes=32", "algo.lr=3e-3", OPTIMISED]


@pytest.mark.parametrize(
    ("overrides", "margin"),
    [
        (["algo.num_envs=32", "algo.num_steps=32", "algo.num_minibatches=2", "train.chunk_updates=80"], 10.0),
        (
            [
                "algo.num_envs=32",
                "algo.num_steps=32",
                "algo.num_minibatches=2",
                "train.chunk_updates=80",
                "network.actor_hidden=[64]",
                "network.actor_gru=64",
            ],
            10.0,
        ),
        (
            [
                "algo.name=a2c",
                "algo.num_envs=32",
                "algo.num_steps=10",
                "algo.lr=2e-3",
                "train.chunk_updates=256",
            ],
            3.0,
        ),
    ],
    ids=["ippo", "ippo_gru", "ia2c"],
)
def test_learns_simple_spread(tmp_path, overrides, margin):
    config, preset = runner.resolve(None, FAST + overrides, seeds=1)
    summary = runner.train(config, RunDir(tmp_path / "run"), preset, progress=False, log=lambda _: None)
    assert summary["eval_return_mean"] > summary["random_return_mean"] + margin, summary
