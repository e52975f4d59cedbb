"""The SePS pre-training stage: the programs that run before a ``sharing.scheme=seps`` run trains.

What SePS is (its config, encoder-decoder, random data, fit, clustering and record)
lives in :mod:`marlax.sharing.seps`; this module runs it. Everything up to the
encoder means is one pure, jittable function of a key (:func:`pretrain`), so seeds
are a ``vmap`` axis; clustering runs on the host (:func:`marlax.sharing.seps.cluster`).
:func:`pretrain_and_cluster` does both for one world outside any run; :func:`stage`
is what the runner calls. ``data=shared`` trains the configured learner meanwhile
(:func:`collect_shared`), which is why the stage sits with the experiments, above
the learners.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from marlax import algos
from marlax.algos.base import Placement
from marlax.envs.core import MultiAgentEnv
from marlax.envs.wrappers import VecEnv
from marlax.errors import MarlaxError
from marlax.experiment.config import SharingConfig
from marlax.sharing.seps import (
    Encoding,
    SePSConfig,
    Transitions,
    adjusted_rand,
    check_world,
    collect_random,
    consensus,
    env_steps,
    fit,
    flatten,
    gradient_steps,
    seed_record,
)


def collect_shared(
    env: MultiAgentEnv, options: SePSConfig, config: Any, key: jax.Array, seed_axis: str | None = None
) -> Transitions:
    """Data from one shared network while the configured learner trains it (pure).

    The learner of ``config.algo`` is built with ``sharing.scheme=full`` and
    ``U = pretrain_steps // algo.batch_steps`` updates (at least one). Before each
    update, ``num_envs`` copies of the world of this stage take ``algo.batch_steps /
    num_envs`` steps with the learner's current policy, so the data are ``U x
    batch_steps`` transitions of the shared policy as it learns, as the authors' code
    gathers them (their replay of its 5,000 A2C updates). The copies are the stage's
    own: the learner's rollouts are its internal state, which the learner protocol
    does not expose.
    """
    batch = config.algo.batch_steps
    updates = max(1, options.pretrain_steps // batch)
    train = dataclasses.replace(
        config.train, total_steps=None, total_updates=updates, chunk_updates=1, seeds=1, eval_every=0
    )
    shared = dataclasses.replace(config, sharing=SharingConfig("full"), train=train)
    learner = algos.build(shared, env, Placement(seed_axis=seed_axis))
    policy = learner.policy
    steps = max(1, batch // options.num_envs)
    vec = VecEnv(env, options.num_envs, sync_axis=seed_axis)
    init_key, reset_key, key = jax.random.split(key, 3)
    obs, env_state = vec.reset(reset_key)
    first = jnp.ones((options.num_envs,), bool)
    carry = policy.initial_carry((options.num_envs,))

    def env_step(c, step_key):
        params, obs, env_state, carry, first = c
        act_key, env_key = jax.random.split(step_key)
        mask = vec.action_mask(env_state)
        action, carry = policy.act(params["actor"], act_key, obs, mask, carry, first)
        next_obs, env_state, reward, terminated, truncated, info = vec.step(env_key, env_state, action)
        done = jnp.logical_or(terminated, truncated)
        out = (obs, action, reward, info["final_obs"])
        return (params, next_obs, env_state, carry, done), out

    def update(c, update_key):
        learner_state, obs, env_state, carry, first = c
        roll = (learner_state.params, obs, env_state, carry, first)
        (_, obs, env_state, carry, first), data = jax.lax.scan(
            env_step, roll, jax.random.split(update_key, steps)
        )
        learner_state, _ = learner.update_chunk(learner_state, jnp.int32(1))
        return (learner_state, obs, env_state, carry, first), data

    start = (learner.init(init_key), obs, env_state, carry, first)
    _, data = jax.lax.scan(update, start, jax.random.split(key, updates))  # [U, T, E, N, ...]
    return flatten(*data)


def pretrain(
    env: MultiAgentEnv,
    options: SePSConfig,
    key: jax.Array,
    config: Any = None,
    seed_axis: str | None = None,
) -> Encoding:
    """Collect pre-training data and fit the encoder-decoder: one seed, pure and jittable.

    ``config`` (the experiment's) is needed only for ``data=shared``, whose learner it
    names. ``seed_axis``: the ``vmap`` axis of seeds this runs under, if any.
    """
    data_key, fit_key = jax.random.split(key)
    if options.data == "shared":
        if config is None:
            raise MarlaxError("seps.data=shared trains the configured learner: pass the experiment config")
        transitions = collect_shared(env, options, config, data_key, seed_axis)
    else:
        transitions = collect_random(env, options, data_key, seed_axis)
    return fit(transitions, env.spec.num_agents, env.spec.action_dim, options, fit_key)


SEED_AXIS = "seps_seeds"


def pretrain_seeds(env: MultiAgentEnv, options: SePSConfig, keys: jax.Array, config: Any = None) -> Encoding:
    """:func:`pretrain` for ``keys [S, 2]``, vmapped over seeds in one compiled program: ``[S, ...]``."""
    if keys.shape[0] == 1:
        one = pretrain(env, options, keys[0], config)
        return jax.tree_util.tree_map(lambda x: x[None], one)
    fn = jax.vmap(lambda k: pretrain(env, options, k, config, SEED_AXIS), axis_name=SEED_AXIS)
    return fn(keys)


# Pre-training programs with at most this many gradient steps (all seeds together) compile with the
# runner's run-once options (LLVM level 0, elemental emitters). Measured on a busy 2-core machine, a
# fit of 620 steps compiled in 5.7 s instead of 28.9 s and ran in 2.4 s instead of 0.7 s; the time
# saved pays for about 80,000 slower steps, so larger programs keep the default options.
FAST_COMPILE_STEPS = 50_000


def compile_options(env: MultiAgentEnv, options: SePSConfig, seeds: int, config: Any = None) -> Any:
    """XLA options for the pre-training program (see :data:`FAST_COMPILE_STEPS`)."""
    from marlax.experiment.runner import run_once_options  # the runner imports this module

    return run_once_options() if seeds * gradient_steps(env, options, config) <= FAST_COMPILE_STEPS else None


def pretrain_and_cluster(
    env: MultiAgentEnv, options: SePSConfig | None = None, key: jax.Array | None = None, config: Any = None
) -> dict[str, Any]:
    """Pre-train and cluster for one world and one key, outside any run.

    Returns the record of one seed (see :func:`seed_record`); its ``groups`` can be
    given to ``marlax.policy.make(env, sharing=groups)``.
    """
    options = options or SePSConfig()
    key = jax.random.PRNGKey(0) if key is None else key
    check_world(env, options)
    program = jax.jit(
        lambda k: pretrain(env, options, k, config), compiler_options=compile_options(env, options, 1, config)
    )
    encoding = program(key)
    return seed_record(env, options, jax.device_get(encoding), seed=0)


def stage(config: Any, env: MultiAgentEnv, log: Any = print) -> dict[str, Any]:
    """The pre-training stage of a run: every seed of ``config`` pre-trained in one vmapped
    program, clustered, and the assignment training uses (:func:`consensus` over seeds).

    Seed ``s`` uses ``PRNGKey(train.seed + s + seps.seed_offset)``. Returns the record the
    runner writes to ``seps.json``.
    """
    options: SePSConfig = config.seps
    check_world(env, options)
    seeds = config.train.seeds
    keys = jax.vmap(jax.random.PRNGKey)(np.arange(seeds) + config.train.seed + options.seed_offset)
    start = time.perf_counter()
    program = jax.jit(
        lambda k: pretrain_seeds(env, options, k, config),
        compiler_options=compile_options(env, options, seeds, config),
    )
    encodings = jax.device_get(program(keys))
    seconds = time.perf_counter() - start
    records = [
        seed_record(
            env, options, jax.tree_util.tree_map(lambda x, s=s: x[s], encodings), config.train.seed + s
        )
        for s in range(seeds)
    ]
    groups, index, agreeing = consensus([r["groups"] for r in records])
    steps = env_steps(options, config)
    record = {
        "groups": list(groups),
        "k": max(groups) + 1,
        "ari": adjusted_rand(groups, env.spec.agent_types),
        "chosen_seed": records[index]["seed"],
        "agreeing_seeds": agreeing,
        "agent_types": list(env.spec.agent_types),
        "env_steps_per_seed": steps,
        "seconds": round(seconds, 3),
        "options": dataclasses.asdict(options),
        "seeds": records,
    }
    log(
        f"seps: {agreeing}/{seeds} seeds agree on K = {record['k']}, groups {record['groups']} "
        f"(adjusted Rand index {record['ari']:.3f} against the agent types; {seconds:.1f} s)"
    )
    return record


__all__ = [
    "FAST_COMPILE_STEPS",
    "SEED_AXIS",
    "collect_shared",
    "compile_options",
    "pretrain",
    "pretrain_and_cluster",
    "pretrain_seeds",
    "stage",
]
