"""The deployed policies' presets: they resolve to the documented learners, worlds, tasks and noise, and
a short training of the MAAC outbound preset already beats its untrained policy.

The full bar (95% greedy success and no collision over 200 noisy episodes, every seed) is measured by
``benchmarks/deploy_policies.py``, not here: it takes minutes.
"""

import jax
import numpy as np
import pytest

import marlax
from marlax import policy
from marlax.experiment import runner
from marlax.experiment.rundir import RunDir

# preset -> (algo.name, network.kind, task)
DEPLOY_PRESETS = {
    "maac_outbound": ("maac", "linear", "outbound"),
    "maac_return": ("maac", "linear", "return"),
    "ppo_outbound": ("ppo", "mlp", "outbound"),
    "ppo_return": ("ppo", "mlp", "return"),
}
# The emulated arena's jitter the policies are trained for (docs/deployment.md): uniform start jitter of
# 3 px and Gaussian actuation noise of 1 px per 10 px move.
START_NOISE, MOVE_NOISE = 3.0, 1.0


@pytest.mark.parametrize("name", sorted(DEPLOY_PRESETS))
def test_preset_resolves_to_documented_world(name):
    algo, network, task = DEPLOY_PRESETS[name]
    config, preset = runner.resolve(name)
    assert preset == name
    assert (config.algo.name, config.network.kind, config.sharing.scheme) == (algo, network, "none")
    assert config.env.id == "base_goal_continuous-v0"
    assert config.train.eval_greedy and config.train.eval_episodes == 200
    world = marlax.make(config.env.id, **config.env.options)
    assert world.task == task
    assert (world.start_noise, world.move_noise) == (START_NOISE, MOVE_NOISE)
    assert world.own_targets  # robot i must reach target i: the goal the broker assigns it
    # The paper's arena: 10 px moves, 10 px collision and 5 px success radii, the swept collision.
    np.testing.assert_allclose(np.linalg.norm(world.moves, axis=-1), 10.0, rtol=1e-6)
    assert (world.collision_radius, world.success_radius, world.swept) == (10.0, 5.0, True)
    starts, targets = (world.bases, world.goals) if task == "outbound" else (world.goals, world.bases)
    np.testing.assert_array_equal(world.start, starts)
    np.testing.assert_array_equal(world.targets, targets)


def test_outbound_and_return_share_the_arena():
    worlds = {}
    for name in DEPLOY_PRESETS:
        config, _ = runner.resolve(name)
        worlds[name] = marlax.make(config.env.id, **config.env.options)
    first = worlds["maac_outbound"]
    for world in worlds.values():
        np.testing.assert_array_equal(world.bases, first.bases)
        np.testing.assert_array_equal(world.goals, first.goals)
        assert world.size == first.size == 400.0


def _successes(config, env, pol, params, episodes, mode):
    """Episodes in which ``success`` fired (a per-episode event, not a per-step mean)."""
    res = runner.evaluate_policy(config, env, pol, params, episodes, mode)
    return int((res["success"] > 0).sum())


def test_short_maac_outbound_training_beats_untrained(tmp_path):
    # 1000 episodes of one seed (the preset trains 3000 x 3). Sampled play is compared: after this short
    # training greedy play may still dither just outside the 5 px radius (0 to 119 greedy successes of
    # 200 were measured, depending on how XLA compiled the run), while sampled play succeeded in 59-74
    # of 200. The untrained (zero-weight) actors are uniformly random: 0 of 2000 episodes succeeded.
    overrides = ["train.total_steps=200000", "train.eval_episodes=8"]
    config, preset = runner.resolve("maac_outbound", overrides, seeds=1)
    runner.train(config, RunDir(tmp_path / "run"), preset, progress=False, log=lambda _: None)
    loaded = policy.load(tmp_path / "run")
    untrained = jax.tree_util.tree_map(lambda x: x[None], loaded.policy.init(jax.random.PRNGKey(0)))
    before = _successes(loaded.config, loaded.env, loaded.policy, untrained, 200, "sample")
    after = _successes(loaded.config, loaded.env, loaded.policy, loaded.params, 200, "sample")
    assert before == 0
    assert after >= 25, (before, after)
