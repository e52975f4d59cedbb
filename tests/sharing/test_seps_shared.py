"""SePS pre-training with ``seps.data=shared``: one shared network acts, and is trained, meanwhile."""

import jax
import numpy as np
import pytest

from marlax.envs.core import make
from marlax.errors import MarlaxError
from marlax.experiment import config as cfg
from marlax.experiment import seps as seps_stage
from marlax.sharing import seps

# A tiny shared A2C whose large step size and zero entropy bonus move its policy within a few dozen
# updates, so that data gathered while it trains visibly change; BPS with colours (2, 2), whose rewards
# depend on the colour at every step whatever the actions.
SHARED = [
    "env.id=bps-v0",
    "env.options.groups=[2,2]",
    "algo.name=a2c",
    "algo.num_envs=4",
    "algo.num_steps=8",
    "algo.lr=0.1",
    "algo.ent_coef=0",
    "network.actor_hidden=[16]",
    "network.critic_hidden=[16]",
    "sharing.scheme=seps",
    "seps.data=shared",
    "seps.num_envs=4",
    "seps.pretrain_steps=1600",
]


def config_for(*overrides: str) -> cfg.Config:
    data = {}
    for text in overrides:
        data = cfg.merge(data, cfg.parse_override(text))
    return cfg.from_dict(data)


def total_variation(actions: np.ndarray, num_actions: int, parts: int) -> np.ndarray:
    """``[parts]``: total variation distance from uniform of the action shares in each of ``parts``
    consecutive parts of ``actions [M]`` (collection order)."""
    chunks = np.array_split(actions, parts)
    shares = np.stack([np.bincount(c, minlength=num_actions) / c.size for c in chunks])
    return 0.5 * np.abs(shares - 1 / num_actions).sum(-1)


def test_shared_data_come_from_the_shared_network_as_it_trains():
    config = config_for(*SHARED)
    env = make(config.env.id, **config.env.options)
    n, num_actions = env.spec.num_agents, env.spec.action_dim

    @jax.jit
    def program(key):
        data_key, random_key, fit_key = jax.random.split(key, 3)
        shared = seps_stage.collect_shared(env, config.seps, config, data_key)
        random = seps.collect_random(env, config.seps, random_key)
        return shared, random, seps.fit(shared, n, num_actions, config.seps, fit_key)

    shared, random, encoding = jax.device_get(program(jax.random.PRNGKey(0)))
    # 50 updates of 4 copies x 8 steps: every agent's transitions of every step.
    assert shared.size == seps.env_steps(config.seps, config) * n == 1600 * n
    assert np.array_equal(shared.agent[:n], np.arange(n))
    # Uniform random actions keep uniform shares throughout (an eighth holds 800 samples: sampling noise
    # alone gives distances of about 0.03, at most 0.05 in the measured draws). The shared policy starts
    # near uniform (a fresh network: the first eighth, about 6 updates) and leaves it as the learner
    # trains it (measured: 0.06-0.08 in the first eighth, 0.2-0.6 in each later one).
    assert total_variation(random.action, num_actions, 8).max() < 0.08
    shared_tv = total_variation(shared.action, num_actions, 8)
    assert shared_tv[0] < 0.12
    assert shared_tv[4:].min() > 0.15 and shared_tv[4:].mean() > 0.25
    # The encoder-decoder learned from these data (its clustering is not asserted: at this size it
    # recovered the colours for one of two keys).
    assert encoding.losses[-1] < encoding.losses[0]


def test_shared_data_need_the_experiment_config():
    config = config_for(*SHARED)
    env = make(config.env.id, **config.env.options)
    with pytest.raises(MarlaxError, match="seps.data=shared trains the configured learner"):
        seps_stage.pretrain(env, config.seps, jax.random.PRNGKey(0))
