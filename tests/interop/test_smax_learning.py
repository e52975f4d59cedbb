"""MAPPO learns a small SMAX battle (JaxMARL's 3m through marlax's adapter) within a CI-sized budget."""

import contextlib

import jax
import jax.numpy as jnp
import numpy as np

from marlax.errors import MarlaxError
from marlax.experiment import runner
from marlax.interop import jaxmarl as mj
from tests.reference_packages import require

with contextlib.suppress(MarlaxError):  # without jaxmarl, require below says so
    mj.import_jaxmarl()  # quietly: jaxmarl prints on import and resets sys.stdout
require("jaxmarl")

# 3m (3 marines against 3 under JaxMARL's heuristic enemy) is the smallest symmetric map. Its battles
# last 14-18 steps, so a 40-step limit only shortens the compiled evaluation scan. 40 updates of 32 envs
# x 32 steps: seed 0 alone reached a win rate of 0.34, seeds 0-2 trained together 0.41, 0.47 and 0.52
# (64 sampled episodes each); the untrained policy 0 every time.
MAPPO_3M = [
    "env.id=jaxmarl/SMAX-3m",
    "env.options.max_steps=40",
    "algo.critic=centralised",
    "algo.normalize_values=true",
    "algo.num_envs=32",
    "algo.num_steps=32",
    "algo.num_minibatches=2",
    "algo.lr=3e-3",
    "train.total_steps=40960",
]


def test_mappo_wins_smax_3m_far_more_often_than_a_random_policy():
    """The trained policy and the untrained one (the same network before its first update: its
    0.01-gain output layer makes it uniform over the available actions, to within 1%) play 64
    episodes each in one call of the same compiled evaluator; a win is the step whose
    ``battle_won`` is 1, an event, so evaluation reports it per episode: 1 where the episode was won."""
    config, _ = runner.resolve(None, MAPPO_3M, seeds=1)
    compiled = runner.compile_learner(config, chunk_updates=config.num_updates)
    state = compiled.start(runner.seed_keys(config, slots=compiled.slots))
    untrained = jax.tree_util.tree_map(jnp.copy, state.params)  # the chunk donates its input
    state, _ = compiled.chunk(state, np.int32(config.num_updates))
    learner = compiled.learner
    both = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a[:1], b[:1]]), state.params, untrained)
    res = runner.evaluate_policy(config, learner.env, learner.policy, both, 64, "sample")
    wins = np.asarray(res["battle_won"])  # [2, 64]: 1 where the episode was won (a per-episode rate)
    assert set(np.round(wins, 4).ravel()) <= {0.0, 1.0}
    np.testing.assert_array_equal(np.asarray(res["win_rate"]), np.round(wins))  # the world's episode rate
    trained_rate, random_rate = wins.mean(axis=1)
    assert trained_rate >= 0.25 and random_rate <= 0.05, (trained_rate, random_rate)
    # The untrained policy is the uniform one over the available actions.
    obs, world = jax.jit(learner.env.reset)(jax.random.PRNGKey(0))
    actor = jax.tree_util.tree_map(lambda p: p[1], both)["actor"]
    logits = learner.policy.action_params(actor, obs)[0]
    assert float(jnp.abs(logits).max()) < 0.05
