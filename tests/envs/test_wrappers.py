"""Wrappers on a tiny counting world whose every transition is known."""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

import marlax
from marlax.envs.core import Discrete, EnvSpec, EnvState, MultiAgentEnv
from marlax.envs.wrappers import AgentId, AutoReset, EpisodeStats, TimeLimit, VecEnv, base_state


@struct.dataclass
class CountState(EnvState):
    total: jax.Array


class Counter(MultiAgentEnv):
    """Two agents add their actions to a running total; the episode terminates at total >= 6."""

    def __init__(self, start: int = 0):
        self.start = start
        self.spec = EnvSpec("counter", 2, (1, 1), (Discrete(3), Discrete(3)), (0, 0), 0, True, 2)

    def observe(self, state):
        return jnp.full((2, 1), state.total, jnp.float32)

    def reset(self, key):
        state = CountState(step=jnp.zeros((), jnp.int32), total=jnp.asarray(self.start, jnp.int32))
        return self.observe(state), state

    def step(self, key, state, actions):
        state = CountState(step=state.step + 1, total=state.total + actions.sum())
        reward = jnp.full((2,), actions.sum(), jnp.float32)
        return self.observe(state), state, reward, state.total >= 6, jnp.zeros((), bool), {}


def test_time_limit_truncates_and_never_terminates():
    env = TimeLimit(Counter(), 3)
    assert env.spec.episode_limit == 3
    obs, state = env.reset(jax.random.PRNGKey(0))
    flags = []
    for _ in range(3):
        obs, state, _, term, trunc, _ = env.step(jax.random.PRNGKey(0), state, jnp.array([0, 0]))
        flags.append((bool(term), bool(trunc)))
    assert flags == [(False, False), (False, False), (False, True)]
    # A step that terminates at the limit is terminated, not truncated.
    obs, state = env.reset(jax.random.PRNGKey(0))
    for _ in range(2):
        obs, state, *_ = env.step(jax.random.PRNGKey(0), state, jnp.array([1, 1]))
    _, _, _, term, trunc, _ = env.step(jax.random.PRNGKey(0), state, jnp.array([1, 1]))
    assert bool(term) and not bool(trunc)


def test_episode_stats_and_auto_reset():
    env = AutoReset(EpisodeStats(Counter()))
    obs, state = env.reset(jax.random.PRNGKey(0))
    step = jax.jit(env.step)
    returns, ends = [], []
    for _ in range(4):
        obs, state, reward, term, trunc, info = step(jax.random.PRNGKey(0), state, jnp.array([1, 1]))
        returns.append(float(info["episode_return"][0]))
        ends.append(bool(info["episode_end"]))
    # Totals 2, 4, 6 (terminates), then a fresh episode: 2.
    assert returns == [2.0, 4.0, 6.0, 2.0]
    assert ends == [False, False, True, False]
    assert float(info["final_obs"][0, 0]) == 2.0 and int(base_state(state).total) == 2


def test_agent_id_appends_one_hot():
    env = AgentId(Counter(start=5))
    obs, _ = env.reset(jax.random.PRNGKey(0))
    np.testing.assert_array_equal(obs, [[5, 1, 0], [5, 0, 1]])
    assert env.spec.obs_dim == 3


def test_vec_env_resets_only_finished_copies():
    vec = VecEnv(EpisodeStats(Counter()), 2)
    obs, state = vec.reset(jax.random.PRNGKey(0))
    actions = jnp.array([[2, 2], [0, 1]])
    for _ in range(2):
        obs, state, reward, term, trunc, info = vec.step(jax.random.PRNGKey(0), state, actions)
    # Copy 0 reached 8 >= 6 and restarted; copy 1 is at 2.
    np.testing.assert_array_equal(np.asarray(term), [True, False])
    np.testing.assert_array_equal(np.asarray(base_state(state).total), [0, 2])
    np.testing.assert_array_equal(np.asarray(info["final_obs"][:, 0, 0]), [8, 2])


def random_play(vec: VecEnv, reset_key, step_key, steps: int):
    """``steps`` steps of uniformly random valid actions from ``vec.reset(reset_key)``: per step
    ``(obs [T, E, N, D], state, reward [T, E, N], done [T, E])``, each after the step."""

    def body(carry, key):
        obs, state = carry
        act_key, key = jax.random.split(key)
        logits = jnp.where(vec.action_mask(state), 0.0, -jnp.inf)
        actions = jax.random.categorical(act_key, logits).astype(jnp.int32)
        obs, state, reward, term, trunc, _ = vec.step(key, state, actions)
        return (obs, state), (obs, state, reward, term | trunc)

    return jax.lax.scan(body, vec.reset(reset_key), jax.random.split(step_key, steps))[1]


def test_vec_env_partial_and_whole_batch_resets_agree():
    """Resetting only the finished copies (any number of slots) equals resetting the whole batch."""
    # Random agents next to one food item load it at scattered times (food levels 1: anyone can).
    env = marlax.make("lbf-v0", size=4, num_food=1, max_food_level=1, max_steps=10)
    batch = 16

    def trajectory(slots):
        vec = VecEnv(env, batch, reset_slots=slots)
        run = jax.jit(lambda: random_play(vec, jax.random.PRNGKey(0), jax.random.PRNGKey(1), 40))
        obs, state, _, done = run()
        return obs, state, jnp.sum(done, axis=-1)

    whole = trajectory(0)  # no slots: every step with an ending resets the whole batch
    counts = set(np.asarray(whole[2]).tolist())
    assert 1 in counts and max(counts) > 2  # below, copies end alone and more than 2 at once (several passes)
    for slots in (1, 2, batch):
        other = trajectory(slots)
        for a, b in zip(jax.tree_util.tree_leaves(whole), jax.tree_util.tree_leaves(other), strict=True):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def primitives(jaxpr) -> set[str]:
    """Every primitive's name in ``jaxpr`` and the programs nested in it."""
    names = set()
    for eqn in jaxpr.eqns:
        names.add(eqn.primitive.name)
        for param in eqn.params.values():
            for sub in param if isinstance(param, (tuple, list)) else (param,):
                inner = getattr(sub, "jaxpr", sub)
                if hasattr(inner, "eqns"):
                    names |= primitives(inner)
    return names


def test_vec_env_default_reset_slots_follow_the_world():
    """Copies of a world that only ends by its time limit end together: one whole-batch pass; a world
    that terminates early resets ``E / 16`` copies per pass."""
    assert not marlax.make("simple_spread-v3").spec.terminates
    assert VecEnv(marlax.make("simple_spread-v3"), 64).reset_slots == 0
    assert marlax.make("lbf-v0").spec.terminates
    assert VecEnv(marlax.make("lbf-v0"), 64).reset_slots == 4
    assert VecEnv(marlax.make("lbf-v0"), 8).reset_slots == 1


def test_vec_env_vmapped_copies_agree_on_a_real_reset_branch():
    """Under ``vmap`` with ``sync_axis`` the reset stays a real branch (a ``cond``, not a select that
    computes the reset at every step) and every mapped copy gets the same result as on its own."""
    env = marlax.make("lbf-v0", size=4, num_food=1, max_food_level=1, max_steps=10)
    seeds, batch = 3, 8

    def trajectory(vec, key):
        obs, _, reward, done = random_play(vec, key, key, 30)
        return obs, reward, done

    keys = jax.random.split(jax.random.PRNGKey(3), seeds)
    for slots in (0, 2):
        synced = VecEnv(env, batch, reset_slots=slots, sync_axis="seeds")
        mapped = jax.vmap(lambda k, vec=synced: trajectory(vec, k), axis_name="seeds")
        assert "cond" in primitives(jax.make_jaxpr(mapped)(keys).jaxpr)
        alone = VecEnv(env, batch, reset_slots=slots)
        unsynced = jax.vmap(lambda k, vec=alone: trajectory(vec, k))
        assert "cond" not in primitives(jax.make_jaxpr(unsynced)(keys).jaxpr)
        out = jax.jit(mapped)(keys)
        on_its_own = jax.jit(lambda k, vec=alone: trajectory(vec, k))  # compiled once, run per seed
        for s in range(seeds):
            ref = on_its_own(keys[s])
            for a, b in zip(jax.tree_util.tree_leaves(out), jax.tree_util.tree_leaves(ref), strict=True):
                np.testing.assert_array_equal(np.asarray(a)[s], np.asarray(b))
        assert np.asarray(out[2]).any()  # episodes ended, so the reset branches ran
