"""Transition-by-transition comparison of marlax particle worlds with mpe2.

``reference_episodes`` plays mpe2 episodes from seeded resets with seeded
random actions and records every observation, reward and state; the marlax
side replays the same actions from the converted initial states in one
compiled, batched scan, so each configuration compiles once.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from marlax.interop.reference import mpe2_state


@dataclasses.dataclass
class Episodes:
    """Reference episodes, stacked over ``S`` seeds and ``T`` steps.

    ``obs [S, T + 1, N, D]`` (zero-padded to the marlax width, index 0 is the
    reset), ``reward [S, T, N]``, ``truncated [S, T]``, ``state [S, T, Z]``
    (mpe2's ``state()`` after each step), ``actions [S, T, N(, 5)]``, the
    converted initial marlax states ``pos/vel [S, E, 2]``, ``step [S]``, and
    mpe2's world before every step ``world_pos/world_vel [S, T, E, 2]``.
    """

    env: object
    obs: np.ndarray
    reward: np.ndarray
    truncated: np.ndarray
    state: np.ndarray
    actions: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    step: np.ndarray
    world_pos: np.ndarray
    world_vel: np.ndarray


def _world(ref) -> tuple[np.ndarray, np.ndarray]:
    world = ref.unwrapped.world
    entities = list(world.agents) + list(world.landmarks)
    pos = np.stack([np.asarray(e.state.p_pos, np.float64) for e in entities])
    vel = np.stack([np.asarray(e.state.p_vel, np.float64) for e in entities])
    return pos, vel


def reference_episodes(ref, seeds, steps: int, continuous: bool) -> Episodes:
    """Play ``ref`` (an mpe2 parallel env) for ``steps`` steps from ``reset(seed)`` for each seed."""
    names = list(ref.possible_agents)
    keys = ("obs", "reward", "truncated", "state", "actions", "pos", "vel", "step", "world_pos", "world_vel")
    out = {k: [] for k in keys}
    env = None
    for seed in seeds:
        first, _ = ref.reset(seed=seed)
        with jax.enable_x64(True):  # keep mpe2's float64 positions exactly
            env, init = mpe2_state(ref, jnp.float64)
            init = jax.tree_util.tree_map(np.asarray, init)
        width = env.spec.obs_dim

        def pad(obs_dict, width=width):
            rows = [np.asarray(obs_dict[name], np.float64) for name in names]
            return np.stack([np.pad(r, (0, width - r.shape[0])) for r in rows])

        rng = np.random.default_rng(1000 + seed)
        if continuous:
            actions = rng.uniform(0.0, 1.0, (steps, len(names), 5)).astype(np.float32)
        else:
            actions = rng.integers(0, 5, (steps, len(names))).astype(np.int32)
        obs, rew, trunc, states, wpos, wvel = [pad(first)], [], [], [], [], []
        for t in range(steps):
            p, v = _world(ref)
            wpos.append(p)
            wvel.append(v)
            o, r, _, tr, _ = ref.step({name: actions[t, i] for i, name in enumerate(names)})
            obs.append(pad(o))
            rew.append([r[name] for name in names])
            trunc.append(all(tr.values()))
            states.append(np.asarray(ref.state(), np.float64))
        out["obs"].append(np.stack(obs))
        out["reward"].append(np.asarray(rew))
        out["truncated"].append(np.asarray(trunc))
        out["state"].append(np.stack(states))
        out["actions"].append(actions)
        out["pos"].append(init.pos)
        out["vel"].append(init.vel)
        out["step"].append(int(init.step))
        out["world_pos"].append(np.stack(wpos))
        out["world_vel"].append(np.stack(wvel))
    return Episodes(env=env, **{k: np.stack(v) for k, v in out.items()})


def marlax_episodes(ep: Episodes, dtype) -> dict[str, np.ndarray]:
    """Replay ``ep.actions`` in marlax from the same initial states (float ``dtype``), batched."""
    from marlax.envs.particle.physics import ParticleState

    env = ep.env

    def play(pos, vel, step, actions):
        state = ParticleState(step=step, pos=pos, vel=vel)

        def body(state, a):
            obs, state, reward, terminated, truncated, _ = env.step(jax.random.PRNGKey(0), state, a)
            return state, (obs, reward, terminated, truncated, env.global_state(state))

        _, out = jax.lax.scan(body, state, actions)
        return (env.observe(ParticleState(step=step, pos=pos, vel=vel)), *out)

    run = jax.jit(jax.vmap(play))
    first, obs, reward, terminated, truncated, gstate = run(
        jnp.asarray(ep.pos, dtype),
        jnp.asarray(ep.vel, dtype),
        jnp.asarray(ep.step, jnp.int32),
        jnp.asarray(ep.actions),
    )
    obs = np.concatenate([np.asarray(first)[:, None], np.asarray(obs)], axis=1)
    return {
        "obs": obs,
        "reward": np.asarray(reward),
        "terminated": np.asarray(terminated),
        "truncated": np.asarray(truncated),
        "state": np.asarray(gstate),
    }


def marlax_transitions(ep: Episodes, dtype) -> dict[str, np.ndarray]:
    """One marlax step from each recorded mpe2 world state (cast to ``dtype``) under its action.

    Returns ``obs [S, T, N, D]`` and ``reward [S, T, N]``, to compare with
    ``ep.obs[:, 1:]`` and ``ep.reward``: rounding cannot accumulate over steps.
    """
    from marlax.envs.particle.physics import ParticleState

    env = ep.env

    def one(pos, vel, step, action):
        obs, _, reward, *_ = env.step(
            jax.random.PRNGKey(0), ParticleState(step=step, pos=pos, vel=vel), action
        )
        return obs, reward

    s, t = ep.actions.shape[:2]
    steps = jnp.broadcast_to(jnp.arange(t, dtype=jnp.int32), (s, t))
    run = jax.jit(jax.vmap(jax.vmap(one)))
    obs, reward = run(jnp.asarray(ep.world_pos, dtype), jnp.asarray(ep.world_vel, dtype), steps, ep.actions)
    return {"obs": np.asarray(obs), "reward": np.asarray(reward)}


def worst_errors(ep: Episodes, got: dict[str, np.ndarray]) -> dict[str, float]:
    """Largest absolute differences of observations, rewards and global states."""
    return {
        "obs": float(np.max(np.abs(got["obs"] - ep.obs))),
        "reward": float(np.max(np.abs(got["reward"] - ep.reward))),
        "state": float(np.max(np.abs(got["state"] - ep.state))),
    }
