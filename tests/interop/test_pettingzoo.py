"""marlax worlds as PettingZoo parallel environments: PettingZoo's own API and seed tests on every
registered world, true-size spaces, team-level episode ends, and a wrapper that adds no logic."""

import jax
import numpy as np
import pytest

from tests.reference_packages import require

require("pettingzoo")

from pettingzoo.test import parallel_api_test, parallel_seed_test  # noqa: E402

import marlax  # noqa: E402
from marlax.envs.wrappers import AgentId  # noqa: E402
from marlax.errors import MarlaxError  # noqa: E402
from marlax.interop.pettingzoo import MarlaxParallelEnv, masks_actions, parallel_env, to_parallel  # noqa: E402
from tests.envs.test_registry import SMALL  # noqa: E402

# The JaxMARL ids (registered by marlax.interop.jaxmarl) have tests of their own in test_jaxmarl.py.
BUILTIN = sorted(i for i in marlax.registered() if not i.startswith("jaxmarl/"))


def world(env_id):
    return marlax.make(env_id, **SMALL.get(env_id, {}))


@pytest.mark.parametrize("env_id", BUILTIN)
def test_registered_world_passes_pettingzoo_api_and_seed_tests(env_id):
    env = world(env_id)
    par = to_parallel(env, render_mode="rgb_array")
    parallel_api_test(par, num_cycles=200)
    # Both copies wrap the same world, so they share its compiled programs.
    parallel_seed_test(lambda: to_parallel(env))
    spec = env.spec
    obs, infos = par.reset(seed=3)
    for i, agent in enumerate(par.possible_agents):
        assert obs[agent].shape == (spec.obs_sizes[i],) and obs[agent].dtype == np.float32
        assert par.observation_space(agent).contains(obs[agent])
        space = par.action_space(agent)
        assert space.n == spec.action_sizes[i] if spec.discrete else space.shape == (spec.action_sizes[i],)
        if masks_actions(env):
            assert infos[agent]["action_mask"].shape == (spec.action_sizes[i],)
            assert infos[agent]["action_mask"].dtype == np.int8
    assert par.state().shape == par.state_space.shape == (spec.state_dim,)
    # One program each, whatever the episode: reset and stepped states have the same types.
    assert par._programs.reset._cache_size() == 1 and par._programs.step._cache_size() == 1
    frame = par.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8 and frame.std() > 0
    par.close()


def test_wrapper_steps_the_world_itself():
    """Observations, rewards and flags are the jitted world's, from the documented key sequence."""
    env = marlax.make("lbf-v0", size=5, num_agents=2, num_food=2, max_steps=8)
    par = to_parallel(env)
    obs, infos = par.reset(seed=11)
    key, sub = jax.random.split(jax.random.PRNGKey(11))
    ref_obs, state = jax.jit(env.reset)(sub)
    np.testing.assert_array_equal(np.stack([obs[a] for a in par.possible_agents]), ref_obs)
    mask = np.asarray(env.action_mask(state))
    for i, a in enumerate(par.possible_agents):
        np.testing.assert_array_equal(infos[a]["action_mask"], mask[i].astype(np.int8))
    step = jax.jit(env.step)
    rng = np.random.default_rng(0)
    for _ in range(8):
        actions = rng.integers(0, 6, size=2)
        obs, rewards, terms, truncs, infos = par.step(dict(zip(par.possible_agents, actions, strict=True)))
        key, sub = jax.random.split(key)
        ref_obs, state, ref_reward, term, trunc, info = step(sub, state, np.asarray(actions, np.int32))
        np.testing.assert_array_equal(np.stack([obs[a] for a in par.possible_agents]), ref_obs)
        assert [rewards[a] for a in par.possible_agents] == pytest.approx(np.asarray(ref_reward).tolist())
        assert all(v == bool(term) for v in terms.values()) and all(v == bool(trunc) for v in truncs.values())
        loaded = np.asarray(
            info["food_loaded"], np.float64
        )  # a per-agent entry: each agent gets its own value
        assert [infos[a]["food_loaded"] for a in par.possible_agents] == pytest.approx(loaded.tolist())
        if bool(term) or bool(trunc):
            break
    np.testing.assert_allclose(par.state(), env.global_state(state))


def test_episode_end_empties_agents_and_programs_compile_once():
    par = parallel_env("simple_spread-v3", num_agents=2, max_cycles=4)
    for seed in (0, 1):
        par.reset(seed=seed)
        steps = 0
        while par.agents:
            obs, rewards, terms, truncs, _ = par.step({a: 0 for a in par.agents})
            steps += 1
        assert steps == 4 and all(truncs.values()) and not any(terms.values())
        with pytest.raises(MarlaxError, match="call reset"):
            par.step({a: 0 for a in par.possible_agents})
    par.reset()  # unseeded: the key continues
    programs = par._programs
    assert programs.reset._cache_size() == 1 and programs.step._cache_size() == 1
    assert to_parallel(par.env)._programs is programs


def test_heterogeneous_spaces_are_true_sizes_and_seeds_repeat():
    env = marlax.make("crware-v0", **SMALL["crware-v0"])
    par = to_parallel(AgentId(env))
    sizes = [par.observation_space(a).shape[0] for a in par.possible_agents]
    assert sizes == [env.spec.obs_dim + env.spec.num_agents] * env.spec.num_agents
    bps = to_parallel(marlax.make("bps_h-v0", **SMALL["bps_h-v0"]))
    assert [bps.observation_space(a).shape[0] for a in bps.possible_agents] == list(bps.spec.obs_sizes)
    first, _ = bps.reset(seed=5)
    again, _ = bps.reset(seed=5)
    other, _ = bps.reset(seed=6)
    assert all(np.array_equal(first[a], again[a]) for a in bps.possible_agents)
    assert not all(np.array_equal(first[a], other[a]) for a in bps.possible_agents)


def test_bad_input_is_one_line():
    par = parallel_env("simple_spread-v3", num_agents=2, max_cycles=4)
    with pytest.raises(MarlaxError, match="call reset"):
        par.step({"agent_0": 0, "agent_1": 0})
    par.reset(seed=0)
    with pytest.raises(MarlaxError, match="no action for live agent 'agent_1'"):
        par.step({"agent_0": 0})
    with pytest.raises(MarlaxError, match="render_mode 'human'"):
        MarlaxParallelEnv(par.env, render_mode="human")
