"""Environment steps per second on simple_spread (3 agents, discrete, random actions), side by side.

Contenders, each at every batch size ``B`` (one step of a batch of ``B``
environments counts ``B`` env steps):

* ``marlax``: ``jit(lax.scan)`` of ``VecEnv(marlax.make("simple_spread-v3"), B).step``
  with random actions drawn inside the scan, on one XLA device.
* ``marlax_sharded``: the same batch split over ``--marlax-devices`` host devices
  with ``shard_map`` (each device steps ``B / devices`` environments), so every
  core works. Only when ``--marlax-devices`` > 1 and it divides ``B``.
* ``jaxmarl``: JaxMARL 0.2.0 ``MPE_simple_spread_v3``, ``vmap`` of its dict-API
  ``step`` (which auto-resets), in the same kind of jitted scan, one device.
* ``vmas``: VMAS's own ``simple_spread`` scenario (natively batched in torch, CPU,
  ``--torch-threads`` threads, ``num_envs = B``, 25-step episodes, discrete
  actions), stepped from Python with done environments reset. Its physics,
  observations and action set (9 discrete moves) are VMAS's, not MPE's.
* ``mpe2``: PettingZoo-API ``simple_spread_v3.parallel_env`` (mpe2 1.2 names it
  ``simple_spread_v4``: the same scenario by default) stepped in a Python
  loop; ``B`` copies stepped one after another for ``B <= --mpe2-max-batch``,
  larger batches are skipped (listed under ``skipped``).

Every JAX contender compiles in this one process with the same XLA flags: XLA's defaults, or with
``--marlax-flags`` the ``marlax`` command's (``marlax.hostflags``: LLVM level 1, YNNPACK for single
dots only); the JSON records which (``settings.xla_flags``).

Compilation is excluded: each contender runs once before timing. Then every
repeat times each contender once, round-robin, and the figure is the median.
The scans carry the observations so that nothing a learner would read is
optimised away. Prints JSON and writes it to ``benchmarks/results/`` (see
``common.result_path``; ``--json-out`` chooses the file).

    python benchmarks/env_throughput.py
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402

LIBS = ("marlax", "marlax_sharded", "jaxmarl", "vmas", "mpe2")
NUM_AGENTS = 3
EPISODE = 25


def marlax_runner(batch: int, steps: int, devices: int) -> Callable[[], None]:
    """A callable stepping ``batch`` marlax environments ``steps`` times over ``devices`` devices."""
    import jax
    import jax.numpy as jnp
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    import marlax
    from marlax.envs.wrappers import VecEnv

    env = marlax.make("simple_spread-v3", num_agents=NUM_AGENTS, max_cycles=EPISODE)
    num_actions = env.spec.action_spaces[0].n
    local = batch // devices
    vec = VecEnv(env, local)

    def uniform(key, state):
        return jax.random.randint(key, (local, NUM_AGENTS), 0, num_actions, dtype=jnp.int32)

    reset, chunk = common.random_rollout(vec, steps, uniform)

    if devices == 1:
        reset_fn = jax.jit(reset)
        chunk_fn = jax.jit(chunk, donate_argnums=(0, 1))
        key = jax.random.PRNGKey(0)
        state, obs = reset_fn(key)
    else:
        mesh = Mesh(jax.devices()[:devices], ("d",))
        spec = PartitionSpec("d")

        def sharded_reset(keys):
            return reset(keys[0])

        def sharded_chunk(state, obs, keys):
            state, obs, key, total = chunk(state, obs, keys[0])
            return state, obs, key[None], total[None]

        reset_fn = jax.jit(jax.shard_map(sharded_reset, mesh=mesh, in_specs=spec, out_specs=spec))
        chunk_fn = jax.jit(
            jax.shard_map(sharded_chunk, mesh=mesh, in_specs=spec, out_specs=spec, check_vma=False),
            donate_argnums=(0, 1),
        )
        key = jax.device_put(jax.random.split(jax.random.PRNGKey(0), devices), NamedSharding(mesh, spec))
        state, obs = reset_fn(key)

    return common.repeated(chunk_fn, state, obs, key)


def jaxmarl_runner(batch: int, steps: int) -> Callable[[], None]:
    import jax
    import jax.numpy as jnp
    import jaxmarl

    env = jaxmarl.make(
        "MPE_simple_spread_v3", num_agents=NUM_AGENTS, num_landmarks=NUM_AGENTS, max_steps=EPISODE
    )
    agents = list(env.agents)
    num_actions = env.action_space(agents[0]).n

    def reset(key):
        obs, state = jax.vmap(env.reset)(jax.random.split(key, batch))
        return state, obs

    def chunk(state, obs, key):
        def body(carry, _):
            state, obs, key, total = carry
            key, act_key, step_key = jax.random.split(key, 3)
            acts = jax.random.randint(act_key, (len(agents), batch), 0, num_actions, dtype=jnp.int32)
            actions = {a: acts[i] for i, a in enumerate(agents)}
            obs, state, reward, _, _ = jax.vmap(env.step)(jax.random.split(step_key, batch), state, actions)
            total = total + sum(reward[a].sum() for a in agents)
            return (state, obs, key, total), None

        (state, obs, key, total), _ = jax.lax.scan(body, (state, obs, key, jnp.zeros(())), None, length=steps)
        return state, obs, key, total

    chunk_fn = jax.jit(chunk, donate_argnums=(0, 1))
    key = jax.random.PRNGKey(0)
    state, obs = jax.jit(reset)(key)
    return common.repeated(chunk_fn, state, obs, key)


def vmas_runner(batch: int, steps: int, threads: int) -> Callable[[], None]:
    import torch
    import vmas

    torch.set_num_threads(threads)
    env = vmas.make_env(
        "simple_spread",
        num_envs=batch,
        device="cpu",
        continuous_actions=False,
        max_steps=EPISODE,
        seed=0,
        n_agents=NUM_AGENTS,
    )
    env.reset()
    sizes = [space.n for space in env.action_space]
    gen = torch.Generator().manual_seed(0)

    def run() -> None:
        total = 0.0
        with torch.no_grad():
            for _ in range(steps):
                actions = [torch.randint(0, n, (batch,), generator=gen) for n in sizes]
                _, rewards, dones, _ = env.step(actions)
                total += float(sum(r.sum() for r in rewards))
                if bool(dones.any()):
                    if bool(dones.all()):
                        env.reset()
                    else:
                        for i in torch.nonzero(dones).flatten().tolist():
                            env.reset_at(i)

    return run


def mpe2_module():
    """mpe2's simple_spread module: ``simple_spread_v3`` (mpe2 < 1.2), else ``simple_spread_v4``, which
    without ``terminate_on_success`` (off by default) is the same scenario."""
    import importlib

    try:
        return importlib.import_module("mpe2.simple_spread_v3")
    except ImportError:
        return importlib.import_module("mpe2.simple_spread_v4")


def mpe2_runner(batch: int, steps: int) -> Callable[[], None]:
    import numpy as np

    module = mpe2_module()
    envs = [
        module.parallel_env(N=NUM_AGENTS, max_cycles=EPISODE, continuous_actions=False) for _ in range(batch)
    ]
    for i, env in enumerate(envs):
        env.reset(seed=i)
    agents = list(envs[0].possible_agents)
    num_actions = envs[0].action_space(agents[0]).n
    rng = np.random.default_rng(0)

    def run() -> None:
        total = 0.0
        for _ in range(steps):
            for env in envs:
                acts = rng.integers(0, num_actions, size=len(agents))
                _, rewards, _, _, _ = env.step({a: int(acts[i]) for i, a in enumerate(agents)})
                total += sum(rewards.values())
                if not env.agents:
                    env.reset()

    return run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--batches", default="1,64,1024,4096", help="comma-separated batch sizes")
    parser.add_argument("--steps", type=int, default=500, help="batched steps per timed repeat (JAX, VMAS)")
    parser.add_argument(
        "--python-steps",
        type=int,
        default=200,
        help="steps per environment copy per timed repeat for the mpe2 Python loop",
    )
    parser.add_argument("--repeats", type=int, default=3, help="timed repeats per contender (median kept)")
    parser.add_argument("--libs", default=",".join(LIBS), help=f"comma-separated subset of {','.join(LIBS)}")
    parser.add_argument(
        "--marlax-devices",
        type=int,
        default=2,
        help="also run marlax split over this many XLA host devices (marlax_sharded; 1: no)",
    )
    parser.add_argument(
        "--torch-threads",
        type=int,
        default=1,
        help="torch threads for VMAS (default 1: with 2 threads on a 2-core machine shared with other "
        "work, VMAS ran an order of magnitude slower than with 1, its threads waiting for each other)",
    )
    parser.add_argument(
        "--mpe2-max-batch",
        type=int,
        default=64,
        help="largest batch the mpe2 Python loop runs (copies stepped in turn)",
    )
    parser.add_argument(
        "--marlax-flags",
        action="store_true",
        help="compile every JAX contender with the marlax command's XLA flags instead of XLA's defaults",
    )
    common.add_output_arg(parser)
    args = parser.parse_args()

    libs = common.parse_choices(parser, args.libs, LIBS, "libs")
    if args.marlax_devices < 2 and "marlax_sharded" in libs:
        libs.remove("marlax_sharded")
    common.force_host_devices(max(args.marlax_devices, 1), marlax_flags=args.marlax_flags)
    import jax

    jax.config.update("jax_platforms", "cpu")
    if args.marlax_devices > len(jax.devices()):
        parser.error(f"--marlax-devices {args.marlax_devices} but jax sees {len(jax.devices())} devices")

    results: dict[str, dict] = {}
    ratios: dict[str, dict] = {}
    skipped: dict[str, dict] = {}
    load_start, ticks_start = common.load_average(), common.cpu_ticks()
    for batch in common.parse_ints(args.batches):
        runs: dict[str, Callable[[], None]] = {}
        steps: dict[str, int] = {}
        skip: dict[str, str] = {}
        warmup: dict[str, float] = {}
        for lib in libs:
            if lib == "marlax":
                runs[lib], steps[lib] = marlax_runner(batch, args.steps, 1), args.steps
            elif lib == "marlax_sharded":
                if batch % args.marlax_devices:
                    skip[lib] = f"batch {batch} is not divisible by {args.marlax_devices} devices"
                    continue
                runs[lib], steps[lib] = marlax_runner(batch, args.steps, args.marlax_devices), args.steps
            elif lib == "jaxmarl":
                runs[lib], steps[lib] = jaxmarl_runner(batch, args.steps), args.steps
            elif lib == "vmas":
                runs[lib], steps[lib] = vmas_runner(batch, args.steps, args.torch_threads), args.steps
            elif lib == "mpe2":
                if batch > args.mpe2_max_batch:
                    skip[lib] = f"Python loop skipped above batch {args.mpe2_max_batch} (--mpe2-max-batch)"
                    continue
                runs[lib], steps[lib] = mpe2_runner(batch, args.python_steps), args.python_steps
        for lib, fn in runs.items():
            warmup[lib] = round(common.timed(fn), 3)  # compiles the JAX contenders
            fn()  # a second untimed call: inputs now have the layout the timed calls see
        load = common.load_average()
        times = common.round_robin(runs, args.repeats)
        entry = {}
        for lib, ts in times.items():
            per_repeat = batch * steps[lib]
            entry[lib] = {
                "steps_per_s": round(per_repeat / common.median(ts), 1),
                "median_s": round(common.median(ts), 4),
                "times_s": [round(t, 4) for t in ts],
                "env_steps_per_repeat": per_repeat,
                "first_call_s": warmup[lib],
            }
        entry["load_average"] = load
        results[str(batch)] = entry
        skipped[str(batch)] = skip
        rates = {lib: entry[lib]["steps_per_s"] for lib in times}
        ratios[str(batch)] = {
            f"{mine}/{other}": common.ratio(rates[mine], rates[other])
            for mine in ("marlax", "marlax_sharded")
            if mine in rates
            for other in rates
            if other != mine
        }
        print(f"batch {batch}: " + ", ".join(f"{k} {v:,.0f}/s" for k, v in rates.items()), file=sys.stderr)

    result = {
        "benchmark": "env_throughput",
        "task": f"simple_spread, {NUM_AGENTS} agents and landmarks, discrete actions, uniform random "
        f"actions, {EPISODE}-step episodes with auto-reset",
        "unit": "env steps per second (one step of a batch of B environments counts B)",
        "settings": {
            "batches": common.parse_ints(args.batches),
            "steps": args.steps,
            "python_steps": args.python_steps,
            "repeats": args.repeats,
            "libs": libs,
            "marlax_devices": args.marlax_devices,
            "torch_threads": args.torch_threads,
            "mpe2_max_batch": args.mpe2_max_batch,
            "xla_flags": os.environ.get("XLA_FLAGS", ""),
        },
        "machine": common.machine(),
        "load_average_start": load_start,
        "load_average_end": common.load_average(),
        "cpu_stolen_share": common.stolen_share(ticks_start),  # hypervisor share over the run
        "results": results,
        "ratios": ratios,
        "skipped": skipped,
        "notes": {
            "first_call_s": "the untimed first repeat, which includes compilation for the JAX contenders "
            "(a second untimed repeat follows before timing)",
            "vmas": "VMAS's own simple_spread scenario: its physics, 14-dim observations, 9 discrete actions",
            "jaxmarl": "jaxmarl's step computes a reset for every environment on every step (its auto-reset)",
            "mpe2": f"{mpe2_module().__name__} parallel_env in a Python loop" if "mpe2" in libs else None,
        },
    }
    common.emit(result, common.result_path("env_throughput", parser, args))


if __name__ == "__main__":
    main()
