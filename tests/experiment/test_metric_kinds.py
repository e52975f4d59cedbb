"""Evaluation reduces each world metric by its declared kind: rate per episode, total, or per-step mean."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from marlax.envs.core import Discrete, EnvSpec, MultiAgentEnv, metric_kinds
from marlax.experiment.evaluate import episodes


class Countdown(MultiAgentEnv):
    """One agent; an episode lasts 4 steps. ``hit`` fires on the last step only, ``count`` is 2 each
    step, ``level`` is the step number."""

    metric_kinds = {"hit": "rate", "count": "total", "level": "mean"}

    def __init__(self):
        self.spec = EnvSpec("countdown-v0", 1, (1,), (Discrete(2),), (0,), 4, True, 1, False)

    def reset(self, key):
        return jnp.zeros((1, 1)), jnp.zeros((), jnp.int32)

    def step(self, key, state, actions):
        step = state + 1
        info = {
            "hit": (step == 4).astype(jnp.float32),
            "count": jnp.float32(2.0),
            "level": step.astype(jnp.float32),
            "other": (step == 4).astype(jnp.float32),  # undeclared: a per-step mean
        }
        return jnp.zeros((1, 1)), step, jnp.zeros(1), jnp.bool_(False), step >= 4, info

    def action_mask(self, state):
        return jnp.ones((1, 2), bool)


class NoCarry:
    needs_entities = False

    def initial_carry(self, batch=()):
        return jnp.zeros((*batch, 0))


def test_each_metric_is_reduced_by_its_kind():
    out = jax.device_get(episodes(Countdown(), NoCarry(), None, jax.random.PRNGKey(0), 3, "random"))
    np.testing.assert_array_equal(out["length"], [4, 4, 4])
    np.testing.assert_array_equal(out["hit"], [1.0, 1.0, 1.0])  # fired in every episode: rate 1
    np.testing.assert_array_equal(out["count"], [8.0, 8.0, 8.0])  # 2 per step over 4 steps
    np.testing.assert_allclose(out["level"], [2.5, 2.5, 2.5])  # mean of 1..4
    np.testing.assert_allclose(out["other"], [0.25, 0.25, 0.25])


@pytest.mark.parametrize(
    ("env_id", "expected"),
    [
        ("base_goal-v0", {"success": "rate", "collision": "rate", "agent_distance": "mean"}),
        ("coverage-v0", {"success": "rate", "agent_collisions": "total", "coverage": "mean"}),
        ("simple_tag-v3", {"catches": "total", "clumping_rate": "rate"}),
        ("jaxmarl/SMAX-3m", {"battle_won": "rate", "win_rate": "rate"}),
    ],
)
def test_worlds_declare_their_metric_kinds(env_id, expected):
    kinds = metric_kinds(env_id)
    assert {k: kinds[k] for k in expected} == expected


def test_a_made_base_goal_world_carries_the_kinds_its_id_declares():
    import marlax

    assert marlax.make("base_goal-v0").metric_kinds["success"] == "rate"
