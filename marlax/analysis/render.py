"""Render an episode of a trained policy with the world's matplotlib renderer."""

from __future__ import annotations

import pathlib
from typing import Any

import jax
import numpy as np

from marlax.envs.core import MultiAgentEnv
from marlax.networks.policy import Policy

EPISODE_KEY = 7  # the key of the episode a render shows, unless the caller gives one


def episode_states(
    env: MultiAgentEnv, policy: Policy, params: Any, key: jax.Array, greedy: bool
) -> tuple[list[Any], float]:
    """The states of one episode of ``policy`` in ``env`` (reset state first) and its return summed
    over agents."""
    horizon = env.spec.episode_limit or 200
    obs, state = jax.jit(env.reset)(key)

    @jax.jit
    def step(key, obs, state, carry, first):
        act_key, env_key = jax.random.split(key)
        mask = env.action_mask(state)
        entities = env.entities(state) if policy.needs_entities else None
        action, carry = policy.act(params["actor"], act_key, obs, mask, carry, first, greedy, entities)
        return (*env.step(env_key, state, action), carry)

    states, total = [state], 0.0
    carry = policy.initial_carry()
    for t, step_key in enumerate(jax.random.split(key, horizon)):
        obs, state, reward, terminated, truncated, _, carry = step(step_key, obs, state, carry, t == 0)
        states.append(state)
        total += float(reward.sum())
        if bool(terminated) or bool(truncated):
            break
    return states, total


def write_gif(env: MultiAgentEnv, states: list[Any], total: float, path: pathlib.Path) -> pathlib.Path:
    """Write ``states`` (one episode, reset state first) as an animated GIF to ``path``, one frame
    per state drawn by ``env.render``, titled with the step and the episode's ``total`` return."""
    return _write(env, states, total, path, gif=True)


def _write(
    env: MultiAgentEnv, states: list[Any], total: float, path: pathlib.Path, gif: bool
) -> pathlib.Path:
    import imageio.v3 as iio
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frames = states if gif else states[-1:]
    images = []
    fig, ax = plt.subplots(figsize=(4, 4), dpi=80)
    for t, state in enumerate(frames):
        ax.clear()
        env.render(state, ax)
        ax.set_title(f"step {t if gif else len(states) - 1}, return {total:.2f}", fontsize=9)
        fig.canvas.draw()
        images.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    plt.close(fig)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{path.suffix}")
    if gif:
        iio.imwrite(tmp, np.stack(images), duration=100, loop=0)
    else:
        iio.imwrite(tmp, images[0])
    tmp.replace(path)
    return path


def render_episode(
    env: MultiAgentEnv,
    policy: Policy,
    params: Any,
    seed_index: int,
    folder: pathlib.Path,
    *,
    gif: bool,
    greedy: bool = False,
    key: jax.Array | None = None,
) -> pathlib.Path:
    """Write ``episode.gif`` (every frame) or ``episode.png`` (last frame) of seed ``seed_index``'s
    ``params`` (``[S, ...]``) to ``folder``."""
    seed_params = jax.tree_util.tree_map(lambda p: p[seed_index], params)
    states, total = episode_states(
        env, policy, seed_params, key if key is not None else jax.random.PRNGKey(EPISODE_KEY), greedy
    )
    return _write(env, states, total, folder / ("episode.gif" if gif else "episode.png"), gif=gif)
