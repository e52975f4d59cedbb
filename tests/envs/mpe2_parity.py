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
    reset), ``reward [S, T, N]``, ``terminated [S, T]``, ``truncated [S, T]``,
    ``state [S, T, Z]`` (mpe2's ``state()`` after each step), ``actions [S, T,
    N(, 5)]``, the converted initial marlax states ``pos/vel [S, E, 2]``,
    ``step [S]``, mpe2's world before every step ``world_pos/world_vel [S, T,
    E, 2]`` and ``valid [S, T]``: whether mpe2 played step ``t`` (an episode
    that ended early repeats its last values, which are excluded).
    """

    env: object
    obs: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    state: np.ndarray
    actions: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    step: np.ndarray
    world_pos: np.ndarray
    world_vel: np.ndarray
    valid: np.ndarray


def _world(ref) -> tuple[np.ndarray, np.ndarray]:
    world = ref.unwrapped.world
    entities = list(world.agents) + list(world.landmarks)
    pos = np.stack([np.asarray(e.state.p_pos, np.float64) for e in entities])
    vel = np.stack([np.asarray(e.state.p_vel, np.float64) for e in entities])
    return pos, vel


def write_state(ref, pos: np.ndarray, vel: np.ndarray, steps: int) -> None:
    """Put the reset mpe2 env ``ref`` into the world ``pos/vel [E, 2]`` after ``steps`` steps."""
    raw = ref.unwrapped
    for e, p, v in zip(list(raw.world.agents) + list(raw.world.landmarks), pos, vel, strict=True):
        e.state.p_pos = np.array(p, np.float64)
        e.state.p_vel = np.array(v, np.float64)
    raw.steps = int(steps)


def _random_actions(rng, steps: int, agents: int, continuous: bool) -> np.ndarray:
    if continuous:
        return rng.uniform(0.0, 1.0, (steps, agents, 5)).astype(np.float32)
    return rng.integers(0, 5, (steps, agents)).astype(np.int32)


def reference_episodes(ref, seeds, steps: int, continuous: bool, version: int | None = None) -> Episodes:
    """Play ``ref`` (an mpe2 parallel env) for ``steps`` steps from ``reset(seed)`` for each seed.

    The marlax world is ``mpe2_state(ref, version=version)``'s (the reference's
    own version unless ``version`` is given). An episode that terminates or is
    truncated before ``steps`` stops there; ``valid`` marks the steps played.
    """
    names = list(ref.possible_agents)
    keys = ("obs", "reward", "terminated", "truncated", "state", "actions", "pos", "vel", "step")
    out = {k: [] for k in keys + ("world_pos", "world_vel", "valid")}
    env = None
    for seed in seeds:
        first, _ = ref.reset(seed=seed)
        with jax.enable_x64(True):  # keep mpe2's float64 positions exactly
            env, init = mpe2_state(ref, jnp.float64, version=version)
            init = jax.tree_util.tree_map(np.asarray, init)
        width = env.spec.obs_dim

        def pad(obs_dict, width=width):
            rows = [np.asarray(obs_dict[name], np.float64) for name in names]
            return np.stack([np.pad(r, (0, width - r.shape[0])) for r in rows])

        actions = _random_actions(np.random.default_rng(1000 + seed), steps, len(names), continuous)
        obs, rew, term, trunc, states, wpos, wvel, valid = [pad(first)], [], [], [], [], [], [], []
        done = False
        for t in range(steps):
            if done:  # repeat the last values; valid = False excludes them
                obs.append(obs[-1])
                for seq in (rew, states, wpos, wvel):
                    seq.append(seq[-1])
                term.append(False)
                trunc.append(False)
                valid.append(False)
                continue
            p, v = _world(ref)
            wpos.append(p)
            wvel.append(v)
            o, r, te, tr, _ = ref.step({name: actions[t, i] for i, name in enumerate(names)})
            obs.append(pad(o))
            rew.append([r[name] for name in names])
            term.append(all(te.values()))
            trunc.append(all(tr.values()))
            states.append(np.asarray(ref.state(), np.float64))
            valid.append(True)
            done = term[-1] or trunc[-1]
        out["obs"].append(np.stack(obs))
        out["reward"].append(np.asarray(rew))
        out["terminated"].append(np.asarray(term))
        out["truncated"].append(np.asarray(trunc))
        out["state"].append(np.stack(states))
        out["actions"].append(actions)
        out["pos"].append(init.pos)
        out["vel"].append(init.vel)
        out["step"].append(int(init.step))
        out["world_pos"].append(np.stack(wpos))
        out["world_vel"].append(np.stack(wvel))
        out["valid"].append(np.asarray(valid))
    return Episodes(env=env, **{k: np.stack(v) for k, v in out.items()})


def reference_transitions(ref, ep: Episodes, step: int) -> dict[str, np.ndarray]:
    """mpe2's step from each recorded world ``ep.world_pos/world_vel`` after ``step`` steps.

    Returns ``obs [S, T, N, D]`` (zero-padded), ``reward [S, T, N]``,
    ``terminated`` and ``truncated [S, T]``; entries where ``ep.valid`` is
    false repeat the recorded world too.
    """
    names = list(ref.possible_agents)
    width = ep.env.spec.obs_dim
    s, t = ep.actions.shape[:2]
    out = {"obs": [], "reward": [], "terminated": [], "truncated": []}
    for i in range(s):
        for j in range(t):
            ref.reset(seed=0)
            write_state(ref, ep.world_pos[i, j], ep.world_vel[i, j], step)
            o, r, te, tr, _ = ref.step({name: ep.actions[i, j, k] for k, name in enumerate(names)})
            rows = [np.asarray(o[name], np.float64) for name in names]
            out["obs"].append(np.stack([np.pad(row, (0, width - row.shape[0])) for row in rows]))
            out["reward"].append([r[name] for name in names])
            out["terminated"].append(all(te.values()))
            out["truncated"].append(all(tr.values()))
    return {k: np.asarray(v).reshape((s, t) + np.asarray(v).shape[1:]) for k, v in out.items()}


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


def marlax_transitions(ep: Episodes, dtype, step: int | None = None, env=None) -> dict[str, np.ndarray]:
    """One marlax step from each recorded mpe2 world state (cast to ``dtype``) under its action.

    Returns ``obs [S, T, N, D]``, ``reward [S, T, N]``, ``terminated`` and
    ``truncated [S, T]``, to compare with ``ep.obs[:, 1:]``, ``ep.reward``...:
    rounding cannot accumulate over steps. The state before step ``t`` has
    taken ``t`` steps, or ``step`` steps when given; ``env`` replaces ``ep.env``.
    """
    from marlax.envs.particle.physics import ParticleState

    env = ep.env if env is None else env

    def one(pos, vel, count, action):
        obs, _, reward, terminated, truncated, _ = env.step(
            jax.random.PRNGKey(0), ParticleState(step=count, pos=pos, vel=vel), action
        )
        return obs, reward, terminated, truncated

    s, t = ep.actions.shape[:2]
    counts = jnp.arange(t, dtype=jnp.int32) if step is None else jnp.full((t,), step, jnp.int32)
    run = jax.jit(jax.vmap(jax.vmap(one)))
    obs, reward, terminated, truncated = run(
        jnp.asarray(ep.world_pos, dtype),
        jnp.asarray(ep.world_vel, dtype),
        jnp.broadcast_to(counts, (s, t)),
        ep.actions,
    )
    return {
        "obs": np.asarray(obs),
        "reward": np.asarray(reward),
        "terminated": np.asarray(terminated),
        "truncated": np.asarray(truncated),
    }


def worst_errors(ep: Episodes, got: dict[str, np.ndarray]) -> dict[str, float]:
    """Largest absolute differences of observations, rewards and global states over the steps mpe2 played."""
    seen = np.concatenate([np.ones_like(ep.valid[:, :1]), ep.valid], axis=1)  # the reset is always seen
    return {
        "obs": float(np.max(np.abs(got["obs"] - ep.obs)[seen])),
        "reward": float(np.max(np.abs(got["reward"] - ep.reward)[ep.valid])),
        "state": float(np.max(np.abs(got["state"] - ep.state)[ep.valid])),
    }


def assert_same_episode_ends(ep: Episodes, got: dict[str, np.ndarray]) -> None:
    """Terminated and truncated flags equal mpe2's on every step it played; never both set."""
    np.testing.assert_array_equal(got["terminated"][ep.valid], ep.terminated[ep.valid])
    np.testing.assert_array_equal(got["truncated"][ep.valid], ep.truncated[ep.valid])
    assert not np.any(got["terminated"] & got["truncated"])


def check_episodes(ref, name: str, options: dict, version: int, seeds, steps: int) -> tuple[Episodes, dict]:
    """Whole float64 episodes of the live reference ``ref`` (built with ``options``) against marlax's
    ``name-v{version}``: equal observation sizes, observations, rewards, states and episode ends."""
    ep = reference_episodes(ref, seeds, steps, options.get("continuous_actions", False), version=version)
    assert ep.env.spec.name == f"{name}-v{version}"
    assert ep.env.spec.obs_sizes == tuple(ref.observation_space(a).shape[0] for a in ref.possible_agents)
    with jax.enable_x64(True):
        got = marlax_episodes(ep, jnp.float64)
    err = worst_errors(ep, got)
    assert max(err.values()) < 1e-5, err
    assert_same_episode_ends(ep, got)
    return ep, got
