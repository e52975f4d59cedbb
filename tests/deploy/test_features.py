"""One feature function for the world and the robot: numpy's features equal the world's JAX ones."""

from __future__ import annotations

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import marlax
from marlax.deploy import export, runtime
from marlax.envs.grid import base_goal_features
from marlax.envs.grid.base_goal import BaseGoalState
from tests.deploy.test_export import config_of, loaded_of

OPTIONS = list(itertools.product(("position", "table1", "critic"), (True, False), (True, False)))


def world_obs(env, positions: np.ndarray) -> np.ndarray:
    """``env.observe`` of every state with robots at ``positions [S, 2, 2]``: ``[S, 2, D]``."""
    observe = jax.jit(jax.vmap(lambda p: env.observe(BaseGoalState(step=jnp.zeros((), jnp.int32), pos=p))))
    return np.asarray(observe(jnp.asarray(positions)))


@pytest.mark.parametrize(("observation", "normalize", "self_first"), OPTIONS)
@pytest.mark.parametrize("world", ["base_goal-v0", "base_goal_continuous-v0"])
def test_numpy_features_equal_the_worlds_on_random_positions(world, observation, normalize, self_first):
    options = dict(observation=observation, normalize=normalize, self_first=self_first, task="return")
    env = marlax.make(world, **options)
    rng = np.random.default_rng(len(observation) + 2 * normalize + self_first)
    positions = rng.uniform(env.lowest, env.highest, size=(200, 2, 2)).astype(np.float32)
    want = world_obs(env, positions)
    got = np.stack(
        [
            base_goal_features.observe(p, env.targets, observation, normalize, self_first, env.size)
            for p in positions
        ]
    )
    assert got.dtype == np.float32 and got.shape == want.shape == (200, 2, env.spec.obs_dim)
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize(
    "options",
    [
        ["env.options.observation=table1"],
        ["env.options.observation=critic", "env.options.normalize=false", "env.options.task=return"],
        ["env.options.observation=position", "env.options.self_first=false", "env.options.num_headings=8"],
    ],
)
def test_the_runtimes_observe_equals_the_continuous_worlds(tmp_path, options):
    overrides = ["env.id=base_goal_continuous-v0", "algo.name=maac", "network.kind=linear", *options]
    loaded = loaded_of([*overrides, "sharing.scheme=none"])
    folder = export.export_loaded(loaded, tmp_path / "export")
    run = runtime.load(folder, "numpy")
    positions = np.random.default_rng(1).uniform(0, 400, size=(300, 2, 2)).astype(np.float32)
    want = world_obs(loaded.env, positions)
    np.testing.assert_allclose(np.stack([run.observe(p) for p in positions]), want, rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(run.moves, loaded.env.moves)
    np.testing.assert_array_equal(run.targets, loaded.env.targets)
    assert config_of(overrides).env.options == run.description["world"]["options"]
