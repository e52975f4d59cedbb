"""JaxMARL worlds in marlax: the conformance check, SMAX's termination, agent types and maps, MPE
parity with marlax's own simple_spread, the registry hook, PettingZoo on adapted worlds, errors."""

import contextlib
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import marlax
from marlax.envs import core
from marlax.envs.particle.physics import ParticleState
from marlax.errors import MarlaxError
from marlax.interop import jaxmarl as mj
from marlax.sharing.assignment import resolve
from tests.envs.conformance import check_env
from tests.reference_packages import require

with contextlib.suppress(MarlaxError):  # without jaxmarl, require below says so
    mj.import_jaxmarl()  # quietly: jaxmarl prints on import and resets sys.stdout
require("jaxmarl")


@pytest.fixture(scope="module")
def smax():
    return mj.make("SMAX-3m", max_steps=10)


def test_adapted_smax_conforms(smax):
    spec = smax.spec
    assert spec.num_agents == 3 and spec.shared_reward and spec.terminates
    assert spec.episode_limit == 11  # JaxMARL counts the step after its test against max_steps
    assert spec.state_dim == 12 * 6 and spec.action_sizes == (8, 8, 8)
    check_env(smax)


def test_adapted_mpe_conforms():
    env = mj.make("MPE_simple_spread_v3", num_agents=2, num_landmarks=2, max_steps=5)
    assert not env.spec.terminates and env.spec.episode_limit == 6
    check_env(env)


def test_smax_terminated_on_battle_end_truncated_at_the_limit(smax):
    step = jax.jit(smax.step)
    key = jax.random.PRNGKey(0)
    _, state = jax.jit(smax.reset)(key)
    stop = jnp.full((3,), 4, jnp.int32)
    units = state.world.state

    def with_units(**fields):
        return state.replace(world=state.world.replace(state=units.replace(**fields)))

    enemies_gone = with_units(
        unit_alive=units.unit_alive.at[3:].set(False), unit_health=units.unit_health.at[3:].set(0)
    )
    _, _, reward, terminated, truncated, info = step(key, enemies_gone, stop)
    assert bool(terminated) and not bool(truncated) and float(info["battle_won"]) == 1.0
    assert float(reward[0]) == pytest.approx(1.0) and len(set(np.asarray(reward).tolist())) == 1
    allies_gone = with_units(
        unit_alive=units.unit_alive.at[:3].set(False), unit_health=units.unit_health.at[:3].set(0)
    )
    _, _, _, terminated, truncated, info = step(key, allies_gone, stop)
    assert bool(terminated) and not bool(truncated) and float(info["battle_won"]) == 0.0
    # Both sides standing when the limit passes: truncated, not terminated.
    late = with_units(step=jnp.asarray(10, jnp.int32)).replace(step=jnp.asarray(10, jnp.int32))
    _, after, _, terminated, truncated, _ = step(key, late, stop)
    assert bool(truncated) and not bool(terminated) and int(after.step) == 11
    _, _, _, terminated, truncated, _ = step(key, state, stop)
    assert not bool(terminated) and not bool(truncated)


def test_smax_maps_agent_types_and_the_maps_smax_cannot_express():
    from jaxmarl.environments.smax import map_name_to_scenario
    from jaxmarl.environments.smax.smax_env import MAP_NAME_TO_SCENARIO

    for name in set(mj.SMAX_MAPS) & set(MAP_NAME_TO_SCENARIO):  # our table agrees with JaxMARL's
        allies, enemies = mj.map_units(name)
        scenario = map_name_to_scenario(name)
        assert (scenario.num_allies, scenario.num_enemies) == (len(allies), len(enemies))
        assert list(np.asarray(scenario.unit_types)) == list(allies + enemies)
    env = mj.make("SMAX-3s5z")
    assert env.spec.agent_types == (2, 2, 2, 3, 3, 3, 3, 3)  # 3 stalkers, 5 zealots
    assert resolve("types", env.spec).groups == (0, 0, 0, 1, 1, 1, 1, 1)
    assert mj.map_units("8m_vs_9m") == ((0,) * 8, (0,) * 9)
    for name in ("MMM", "MMM2", "1c3s5z", "2c_vs_64zg"):
        with pytest.raises(MarlaxError, match="cannot express"):
            mj.make(f"SMAX-{name}")


def test_mpe_simple_spread_steps_as_marlax_simple_spread():
    """From the same state the two implementations agree to float32 rounding, transition by
    transition (1e-6 measured, 1e-5 asserted) and over whole episodes, where the stiff contact
    force amplifies rounding (2e-5 measured after 25 steps, 1e-4 asserted). Where they differ: a
    JaxMARL episode lasts one step longer (26 steps for max_steps 25; mpe2 and marlax stop at 25)."""
    n = 3
    theirs = mj.make("MPE_simple_spread_v3", num_agents=n, num_landmarks=n)
    ours = marlax.make("simple_spread-v3", num_agents=n)

    def as_marlax(state):
        return ParticleState(step=state.step, pos=state.world.p_pos, vel=state.world.p_vel)

    def episode(key, actions, squeeze):
        _, state = theirs.reset(key)
        # Squeezed spawns make agents collide, so the contact force is exercised.
        state = state.replace(world=state.world.replace(p_pos=state.world.p_pos.at[:n].multiply(squeeze)))

        def body(carry, a):
            state, own = carry
            obs, nxt, reward, term, trunc, _ = theirs.step(key, state, a)
            obs1, _, reward1, term1, trunc1, info = ours.step(key, as_marlax(state), a)
            obs2, own, _, _, _, _ = ours.step(key, own, a)
            out = (obs - obs1, reward - reward1, obs - obs2, info["collisions"], trunc, trunc1, term | term1)
            return (nxt, own), out

        return jax.lax.scan(body, (state, as_marlax(state)), actions)[1]

    keys = jax.random.split(jax.random.PRNGKey(0), 32)
    actions = jax.random.randint(jax.random.PRNGKey(1), (2, 32, 26, n), 0, 5)
    run = jax.jit(jax.vmap(episode, in_axes=(0, 0, None)))
    for acts, squeeze in zip(actions, (1.0, 0.3), strict=True):
        d_obs, d_reward, drift, collisions, trunc, trunc1, term = (
            np.asarray(x) for x in run(keys, acts, squeeze)
        )
        assert np.abs(d_obs).max() < 1e-5 and np.abs(d_reward).max() < 1e-5
        assert np.abs(drift[:, :25]).max() < 1e-4
        assert collisions.sum() > 50  # contacts happened
        assert not term.any()
        assert np.all(np.flatnonzero(trunc1[0]) == [24, 25]) and np.all(np.flatnonzero(trunc[0]) == [25])


def test_heterogeneous_mpe_is_padded_and_typed():
    env = mj.make("MPE_simple_speaker_listener_v4")
    spec = env.spec
    assert spec.obs_sizes == (3, 11) and spec.action_sizes == (3, 5) and spec.agent_types == (0, 1)
    obs, state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    assert obs.shape == (2, 11) and not np.any(np.asarray(obs)[0, 3:])
    np.testing.assert_array_equal(env.action_mask(state), [[1, 1, 1, 0, 0], [1, 1, 1, 1, 1]])
    tag = mj.make("MPE_simple_tag_v3", num_good_agents=1, num_adversaries=2, num_obs=1)
    assert tag.spec.obs_sizes == (12, 12, 10) and tag.spec.agent_types == (0, 0, 1)


def test_pettingzoo_on_adapted_worlds(smax):
    require("pettingzoo")
    from pettingzoo.test import parallel_api_test, parallel_seed_test

    from marlax.interop.pettingzoo import to_parallel

    for env in (smax, mj.make("MPE_simple_spread_v3", num_agents=2, num_landmarks=2, max_steps=5)):
        par = to_parallel(env, render_mode="rgb_array")
        assert par.possible_agents == list(env.agent_names)
        parallel_api_test(par, num_cycles=30)
        parallel_seed_test(lambda env=env: to_parallel(env))
        obs, infos = par.reset(seed=0)
        assert ("action_mask" in infos[par.possible_agents[0]]) == (env is smax)
        assert par.render().shape[2] == 3
        assert par._programs.step._cache_size() == 1  # reset and stepped states have one type


def test_registered_ids_and_errors(monkeypatch):
    marlax.registered()  # load the built-in entries before the registry is copied
    monkeypatch.setattr(core, "_REGISTRY", dict(core._REGISTRY))
    mj.register_worlds()
    ids = marlax.registered()
    assert {"jaxmarl/SMAX-3s5z", "jaxmarl/SMAX-8m_vs_9m", "jaxmarl/MPE_simple_spread_v3"} <= set(ids)
    env = marlax.make("jaxmarl/MPE_simple_spread_v3", num_agents=2, max_steps=4)
    assert env.spec.num_agents == 2 and env.spec.name == "jaxmarl/MPE_simple_spread_v3"
    with pytest.raises(MarlaxError, match="did you mean: max_steps"):
        marlax.make("jaxmarl/SMAX-3m", max_step=4)
    with pytest.raises(MarlaxError, match="has no option 'local_ratio'"):
        mj.make("MPE_simple_tag_v3", local_ratio=0.5)
    with pytest.raises(MarlaxError, match="did you mean: 3m"):
        mj.make("SMAX-3n")
    with pytest.raises(MarlaxError, match="unknown JaxMARL environment"):
        mj.make("no_such_world")
    monkeypatch.setitem(sys.modules, "jaxmarl", None)  # as if the extra were not installed
    with pytest.raises(MarlaxError, match=r'pip install "marlax\[jaxmarl\]"') as err:
        marlax.make("jaxmarl/SMAX-3m")
    assert "\n" not in str(err.value)
