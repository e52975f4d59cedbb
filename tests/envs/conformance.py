"""The conformance check every registered environment must pass.

``check_env(env)`` exercises the contract of :mod:`marlax.envs.core`: shapes and
dtypes, jit and vmap, determinism under a fixed key, finite values, team-level
termination/truncation flags, the action mask, auto-reset and the entity view.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from marlax.envs.core import MultiAgentEnv
from marlax.envs.wrappers import AutoReset, VecEnv


def random_actions(env: MultiAgentEnv, key: jax.Array, state) -> jax.Array:
    """Uniformly random valid actions ``[N]`` (discrete) or ``[N, A]`` (continuous)."""
    spec = env.spec
    if spec.discrete:
        mask = env.action_mask(state)
        logits = jnp.where(mask, 0.0, -jnp.inf)
        return jax.random.categorical(key, logits).astype(jnp.int32)
    return jax.random.uniform(key, (spec.num_agents, spec.action_dim), minval=-1.0, maxval=1.0)


def rollout(env: MultiAgentEnv, key: jax.Array, num_steps: int):
    """Roll ``env`` (auto-reset) with random actions: stacked per-step outputs."""
    env = AutoReset(env)
    reset_key, key = jax.random.split(key)
    obs, state = env.reset(reset_key)

    def body(carry, step_key):
        obs, state = carry
        act_key, step_key = jax.random.split(step_key)
        actions = random_actions(env, act_key, state)
        obs2, state2, reward, terminated, truncated, info = env.step(step_key, state, actions)
        return (obs2, state2), (obs, reward, terminated, truncated, info["final_obs"])

    _, out = jax.lax.scan(body, (obs, state), jax.random.split(key, num_steps))
    return out


def check_env(env: MultiAgentEnv, num_steps: int | None = None, batch: int = 3) -> None:
    """Assert that ``env`` honours the environment contract."""
    spec = env.spec
    n, d = spec.num_agents, spec.obs_dim
    assert len(spec.obs_sizes) == n and len(spec.action_spaces) == n and len(spec.agent_types) == n
    if num_steps is None:
        num_steps = 2 * spec.episode_limit + 2 if spec.episode_limit else 50

    key = jax.random.PRNGKey(0)
    obs, state = jax.jit(env.reset)(key)
    assert obs.shape == (n, d), (obs.shape, (n, d))
    assert obs.dtype == jnp.float32
    mask = jax.jit(env.action_mask)(state)
    assert mask.shape == (n, spec.action_dim) and mask.dtype == jnp.bool_
    assert bool(jnp.all(jnp.any(mask, axis=-1))), "every agent needs at least one valid action"
    assert jax.jit(env.global_state)(state).shape == (spec.state_dim,)
    assert np.allclose(jax.jit(env.observe)(state), obs)
    check_entities(env, jax.jit(env.entities)(state))

    actions = jax.jit(random_actions, static_argnums=0)(env, key, state)
    obs2, state2, reward, terminated, truncated, info = jax.jit(env.step)(key, state, actions)
    assert obs2.shape == (n, d) and reward.shape == (n,)
    assert terminated.shape == () and truncated.shape == ()
    assert terminated.dtype == jnp.bool_ and truncated.dtype == jnp.bool_
    assert int(state2.step) == int(state.step) + 1
    for leaf in jax.tree_util.tree_leaves(info):
        assert isinstance(leaf, jax.Array)

    run = jax.jit(rollout, static_argnums=(0, 2))
    traj_a = run(env, key, num_steps)
    traj_b = run(env, key, num_steps)
    for a, b in zip(jax.tree_util.tree_leaves(traj_a), jax.tree_util.tree_leaves(traj_b), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    obs_t, reward_t, term_t, trunc_t, final_t = traj_a
    assert np.all(np.isfinite(obs_t)) and np.all(np.isfinite(reward_t)) and np.all(np.isfinite(final_t))
    assert not np.any(np.asarray(term_t) & np.asarray(trunc_t)), "a step is terminated or truncated, not both"
    if not spec.terminates:  # such worlds end by their time limit only (VecEnv relies on it)
        assert not np.any(np.asarray(term_t)), "spec.terminates is False, yet an episode terminated"
    if spec.episode_limit:
        assert np.any(np.asarray(term_t) | np.asarray(trunc_t)), "episodes must end within the limit"
        # After an episode ends the next observation starts a fresh episode.
        ends = np.flatnonzero(np.asarray(term_t) | np.asarray(trunc_t))
        first = ends[0]
        if first + 1 < num_steps:
            assert not np.allclose(obs_t[first + 1], final_t[first])

    vec = VecEnv(env, batch)
    vobs, vstate = jax.jit(vec.reset)(key)
    assert vobs.shape == (batch, n, d)
    vact = jax.jit(jax.vmap(lambda k, s: random_actions(env, k, s)))(jax.random.split(key, batch), vstate)
    out = jax.jit(vec.step)(key, vstate, vact)
    assert out[0].shape == (batch, n, d) and out[2].shape == (batch, n) and out[3].shape == (batch,)
    batched = jax.jit(jax.vmap(env.entities))(vstate)
    assert batched.pos.shape[0] == batch and batched.feat.shape[0] == batch


def check_entities(env: MultiAgentEnv, ent) -> None:
    """``entities`` shapes and dtypes: ``E >= N`` entities, the agents first and always present."""
    n = env.spec.num_agents
    e = ent.pos.shape[0]
    assert e >= n and ent.pos.shape == (e, 2) and ent.vel.shape == (e, 2), (ent.pos.shape, ent.vel.shape)
    assert ent.pos.dtype == jnp.float32 and ent.vel.dtype == jnp.float32
    assert ent.kind.shape == (e,) and ent.kind.dtype == jnp.int32
    assert ent.feat.ndim == 2 and ent.feat.shape[0] == e and ent.feat.dtype == jnp.float32
    assert ent.present.shape == (e,) and ent.present.dtype == jnp.bool_
    assert bool(jnp.all(ent.present[:n])), "agents are always present"
    present = np.asarray(ent.present)
    assert np.all(np.isfinite(np.asarray(ent.pos)[present]))
    assert np.all(np.isfinite(np.asarray(ent.feat)[present]))
