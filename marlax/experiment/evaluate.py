"""Evaluation: whole episodes of a trained policy (or of uniform random actions).

Episodes run in parallel (``vmap``) for the environment's episode limit; steps
after an episode ends are masked out. Returns are summed over agents, as the
papers report them.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from marlax.envs.core import MultiAgentEnv
from marlax.envs.scripted import random_actions
from marlax.networks.policy import Policy

DEFAULT_HORIZON = 1000


def episodes(
    env: MultiAgentEnv, policy: Policy, params: Any, key: jax.Array, num_episodes: int, mode: str
) -> dict[str, jax.Array]:
    """Run ``num_episodes`` episodes of ``policy`` with ``params`` in world ``env``; ``mode`` is
    ``"sample"``, ``"greedy"`` or ``"random"``.

    Returns ``{"return": [B] summed over agents, "agent_return": [B, N],
    "length": [B]}`` plus every scalar metric the environment reports in ``info``,
    reduced over each episode by its kind (``env.unwrapped.metric_kinds``: 1 if an
    event fired at any step, the sum over steps, or the per-step mean, the default),
    and the world's per-episode indicators (``env.unwrapped.episode_rates``).
    """
    horizon = env.spec.episode_limit or DEFAULT_HORIZON
    space = env.spec.action_spaces[0]

    def act(key, obs, state, carry, first):
        mask = env.action_mask(state)
        if mode == "random":
            return random_actions(env, key, mask), carry
        entities = env.entities(state) if policy.needs_entities else None
        action, carry = policy.act(
            params["actor"], key, obs, mask, carry, first, greedy=mode == "greedy", entities=entities
        )
        return (action if env.spec.discrete else jnp.clip(action, space.low, space.high)), carry

    def one(key):
        reset_key, key = jax.random.split(key)
        obs, state = env.reset(reset_key)

        def body(carry, step_key):
            obs, state, actor_carry, alive, ret, length = carry
            act_key, env_key = jax.random.split(step_key)
            first = length == 0  # the episode is not reset inside the scan: only step 0 opens one
            action, actor_carry = act(act_key, obs, state, actor_carry, first)
            obs, state, reward, terminated, truncated, info = env.step(env_key, state, action)
            scalars = {
                k: v.astype(jnp.float32) * alive
                for k, v in info.items()
                if v.ndim == 0 and not k.startswith(("episode_", "final_"))
            }
            ret = ret + reward * alive
            length = length + alive
            alive = alive * (1.0 - jnp.logical_or(terminated, truncated))
            return (obs, state, actor_carry, alive, ret, length), scalars

        returns = jnp.zeros(env.spec.num_agents)
        init = (obs, state, policy.initial_carry(), jnp.ones(()), returns, jnp.zeros(()))
        (_, _, _, _, ret, length), scalars = jax.lax.scan(body, init, jax.random.split(key, horizon))
        out = {"return": ret.sum(), "agent_return": ret, "length": length}
        kinds = getattr(env.unwrapped, "metric_kinds", {})
        for k, v in scalars.items():  # [T] each: reduced by the metric's kind (envs.core.METRIC_KINDS)
            kind = kinds.get(k, "mean")
            if kind == "rate":
                out[k] = (v.sum() > 0).astype(jnp.float32)
            elif kind == "total":
                out[k] = v.sum()
            else:
                out[k] = v.sum() / jnp.maximum(length, 1.0)
        # Per-episode indicators a world defines from a per-step one (``episode_rates``: name ->
        # (metric, rule)): 1 when the metric held in more than half of the episode's steps
        # (``majority``) or in any of them (``any``); their mean over episodes is a rate of episodes
        # (simple_tag's clumping rate, SMAX's win rate).
        for name, (metric, rule) in getattr(env.unwrapped, "episode_rates", {}).items():
            out[name] = (out[metric] > (0.5 if rule == "majority" else 0.0)).astype(jnp.float32)
        return out

    return jax.vmap(one)(jax.random.split(key, num_episodes))
