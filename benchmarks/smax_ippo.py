"""IPPO on SMAX through marlax, beside JaxMARL's own environment loop, in one run: env steps per second.

Contenders, timed in turn in every round (``--repeats`` rounds, medians reported), all on
the same SMAX map (``--map``, default ``3m``: 3 marines against 3 marines under JaxMARL's
heuristic enemy), the same ``--num-envs`` environments and the same number of environment
steps per timed call (``--updates`` x ``--num-envs`` x ``--num-steps``):

* ``marlax_ippo``: marlax's PPO with independent critics and full sharing (IPPO) training on
  ``jaxmarl/SMAX-<map>`` as ``marlax train`` builds it (``runner.resolve`` ->
  ``runner.build_compiled``; one compiled chunk of ``--updates`` updates per call, 4
  epochs x 4 minibatches per update, 64x64 tanh networks): rollouts, action masks, GAE and
  the gradient steps, the whole of training;
* ``jaxmarl_loop``: JaxMARL's own ``HeuristicEnemySMAX.step`` (its auto-reset included) under
  ``jit(lax.scan(vmap(...)))`` with uniformly random available actions: the environment alone,
  as JaxMARL's own training scripts step it;
* ``marlax_adapter_loop``: the same random-action loop through marlax's adapter
  (``marlax.make("jaxmarl/SMAX-<map>")`` in a ``VecEnv``, marlax's batch auto-reset): what the
  adapter and marlax's batching add to JaxMARL's loop.

Compile times are reported apart (``lower().compile()`` of each program) and excluded from
the steps per second. One XLA device, with the flags ``marlax train`` sets.

    python benchmarks/smax_ippo.py
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402


def marlax_ippo(map_name: str, num_envs: int, num_steps: int, updates: int):
    """``(compile seconds, run)``: ``run()`` trains ``updates`` more updates of marlax's IPPO."""
    import jax
    import numpy as np

    from marlax.experiment import runner

    overrides = [
        f"env.id=jaxmarl/SMAX-{map_name}",
        f"algo.num_envs={num_envs}",
        f"algo.num_steps={num_steps}",
        "algo.critic=independent",
        "sharing.scheme=full",
        f"train.total_steps={num_envs * num_steps * updates}",
    ]
    config, _ = runner.resolve(None, overrides, seeds=1)
    compiled = runner.build_compiled(config, chunk_updates=updates)
    state = jax.block_until_ready(compiled.start(runner.seed_keys(config, slots=compiled.slots)))
    start = time.perf_counter()
    fn = compiled.chunk.lower(state, np.int32(updates)).compile()
    compile_s = time.perf_counter() - start
    carry = [state]

    def run() -> None:
        carry[0], metrics = fn(carry[0], np.int32(updates))
        jax.block_until_ready(metrics)

    return compile_s, run


def jaxmarl_loop(map_name: str, num_envs: int, steps: int):
    """``(compile seconds, run)``: ``run()`` steps JaxMARL's SMAX ``steps`` times in ``num_envs`` copies."""
    import jax
    import jax.numpy as jnp

    import marlax

    env = marlax.make(f"jaxmarl/SMAX-{map_name}").jaxmarl_env  # the HeuristicEnemySMAX itself
    agents = list(env.agents)

    def random_actions(key, state):
        avail = env.get_avail_actions(state)
        keys = jax.random.split(key, len(agents))
        return {
            a: jax.random.categorical(k, jnp.where(avail[a], 0.0, -jnp.inf)).astype(jnp.int32)
            for a, k in zip(agents, keys, strict=True)
        }

    def chunk(state, key):
        def body(carry, _):
            state, key, total = carry
            key, act_key, step_key = jax.random.split(key, 3)
            actions = jax.vmap(random_actions)(jax.random.split(act_key, num_envs), state)
            _, state, reward, _, _ = jax.vmap(env.step)(jax.random.split(step_key, num_envs), state, actions)
            return (state, key, total + sum(r.sum() for r in reward.values())), None

        (state, key, total), _ = jax.lax.scan(body, (state, key, jnp.zeros(())), None, length=steps)
        return state, key, total

    key = jax.random.PRNGKey(0)
    _, state = jax.jit(jax.vmap(env.reset))(jax.random.split(key, num_envs))
    start = time.perf_counter()
    fn = jax.jit(chunk, donate_argnums=0).lower(state, key).compile()
    compile_s = time.perf_counter() - start
    carry = [state, key]

    def run() -> None:
        state, key, total = fn(*carry)
        carry[:] = [state, key]
        jax.block_until_ready(total)

    return compile_s, run


def marlax_adapter_loop(map_name: str, num_envs: int, steps: int):
    """``(compile seconds, run)``: the random-action loop through marlax's adapter and ``VecEnv``."""
    import jax

    import marlax
    from marlax.envs.scripted import random_actions
    from marlax.envs.wrappers import VecEnv

    world = marlax.make(f"jaxmarl/SMAX-{map_name}")
    vec = VecEnv(world, num_envs)

    def sample(key, state):
        masks = vec.action_mask(state)  # [E, N, A]: SMAX's available actions
        return jax.vmap(lambda k, m: random_actions(world, k, m))(jax.random.split(key, num_envs), masks)

    reset, chunk = common.random_rollout(vec, steps, sample)
    state, obs = jax.jit(reset)(jax.random.PRNGKey(0))
    key = jax.random.PRNGKey(1)
    start = time.perf_counter()
    fn = jax.jit(chunk, donate_argnums=(0, 1)).lower(state, obs, key).compile()
    compile_s = time.perf_counter() - start
    return compile_s, common.repeated(fn, state, obs, key)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--map", default="3m", help="SMAX map (see marlax.interop.jaxmarl.SMAX_MAPS)")
    parser.add_argument("--num-envs", type=int, default=64, help="environments stepped together")
    parser.add_argument("--num-steps", type=int, default=32, help="rollout length of one IPPO update")
    parser.add_argument("--updates", type=int, default=5, help="IPPO updates per timed call")
    parser.add_argument("--repeats", type=int, default=3, help="rounds, alternating the contenders")
    common.add_output_arg(parser)
    args = parser.parse_args()
    common.force_host_devices(1, marlax_flags=True)
    load_start, ticks = common.load_average(), common.cpu_ticks()
    steps = args.updates * args.num_steps  # per environment, per timed call
    contenders = {
        "marlax_ippo": marlax_ippo(args.map, args.num_envs, args.num_steps, args.updates),
        "jaxmarl_loop": jaxmarl_loop(args.map, args.num_envs, steps),
        "marlax_adapter_loop": marlax_adapter_loop(args.map, args.num_envs, steps),
    }
    runs = {name: run for name, (_, run) in contenders.items()}
    for run in runs.values():  # one untimed call each: first-call costs stay out of the figures
        run()
    times = common.round_robin(runs, args.repeats)
    env_steps = steps * args.num_envs
    results = {}
    for name, (compile_s, _) in contenders.items():
        median_s = common.median(times[name])
        results[name] = {
            "compile_s": round(compile_s, 2),
            "seconds": [round(t, 4) for t in times[name]],
            "median_s": round(median_s, 4),
            "env_steps_per_s": round(env_steps / median_s),
        }
        print(f"{name}: {results[name]['env_steps_per_s']} env steps/s", file=sys.stderr)
    rate = {k: v["env_steps_per_s"] for k, v in results.items()}
    common.emit(
        {
            "benchmark": "smax_ippo",
            "map": args.map,
            "num_envs": args.num_envs,
            "num_steps": args.num_steps,
            "updates_per_call": args.updates,
            "env_steps_per_call": env_steps,
            "repeats": args.repeats,
            "results": results,
            "ippo_over_jaxmarl_loop": common.ratio(rate["marlax_ippo"], rate["jaxmarl_loop"]),
            "adapter_over_jaxmarl_loop": common.ratio(rate["marlax_adapter_loop"], rate["jaxmarl_loop"]),
            "machine": common.machine(),
            "load_average_start": load_start,
            "load_average_end": common.load_average(),
            "stolen_share": common.stolen_share(ticks),
        },
        common.result_path("smax_ippo", parser, args),
    )


if __name__ == "__main__":
    main()
