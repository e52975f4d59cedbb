"""Environment steps per second of marlax's grid worlds against their reference packages.

Two worlds, each with uniform random *valid* actions:

* level-based foraging: marlax ``lbf-v0`` (8x8 grid, 2 agents, 3 food, levels
  1..2, 50-step limit) against lbforaging 2.0.0 ``Foraging-8x8-2p-3f-v3``;
* robot warehouse: marlax ``rware-v0`` (tiny layout, 2 agents, request queue 2,
  500-step limit) against rware 2.0.0 ``rware-tiny-2ag-v2``.

marlax runs ``jit(lax.scan)`` of ``VecEnv(env, B).step`` at each batch size
``B`` with actions drawn inside the scan from ``action_mask``; the references
run their Python ``step`` loop on one environment (``B = 1``; more copies
stepped in turn up to ``--ref-max-batch``). A finished episode is reset.
Compilation is excluded (two untimed calls first); the repeats alternate
between contenders and the median is reported, with ratios of marlax at each
batch to the reference at batch 1.

    python benchmarks/grid_throughput.py
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402

WORLDS = {
    "lbf": {
        "marlax_id": "lbf-v0",
        "options": {
            "size": 8,
            "num_agents": 2,
            "num_food": 3,
            "min_player_level": 1,
            "max_player_level": 2,
            "max_steps": 50,
        },
        "reference": "Foraging-8x8-2p-3f-v3",
        "package": "lbforaging",
    },
    "rware": {
        "marlax_id": "rware-v0",
        "options": {"layout": "tiny", "num_agents": 2, "request_queue_size": 2, "max_steps": 500},
        "reference": "rware-tiny-2ag-v2",
        "package": "rware",
    },
}


def marlax_runner(world: dict, batch: int, steps: int) -> Callable[[], None]:
    import jax
    import jax.numpy as jnp

    import marlax
    from marlax.envs.wrappers import VecEnv

    env = marlax.make(world["marlax_id"], **world["options"])
    vec = VecEnv(env, batch)

    def valid(key, state):  # uniform over each agent's valid actions
        logits = jnp.where(vec.action_mask(state), 0.0, -jnp.inf)  # [B, N, A]
        return jax.random.categorical(key, logits).astype(jnp.int32)

    reset, chunk = common.random_rollout(vec, steps, valid)

    chunk_fn = jax.jit(chunk, donate_argnums=(0, 1))
    key = jax.random.PRNGKey(0)
    state, obs = jax.jit(reset)(key)
    return common.repeated(chunk_fn, state, obs, key)


def reference_runner(name: str, world: dict, batch: int, steps: int) -> Callable[[], None]:
    import gymnasium as gym
    import numpy as np

    __import__(world["package"])  # registers the reference's ids with gymnasium
    envs = [gym.make(world["reference"], disable_env_checker=True) for _ in range(batch)]
    for i, env in enumerate(envs):
        env.reset(seed=i)
    rng = np.random.default_rng(0)

    if name == "lbf":

        def actions(env):
            valid = env.unwrapped._valid_actions  # the reference's own mask: {player: [Action]}
            return [valid[p][rng.integers(len(valid[p]))].value for p in env.unwrapped.players]
    else:

        def actions(env):
            return [int(a) for a in rng.integers(0, env.action_space[0].n, size=len(env.action_space))]

    def run() -> None:
        total = 0.0
        for _ in range(steps):
            for env in envs:
                _, rewards, terminated, truncated, _ = env.step(actions(env))
                total += float(np.sum(rewards))
                if np.any(terminated) or np.any(truncated):
                    env.reset()

    return run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--worlds", default="lbf,rware", help="comma-separated subset of lbf,rware")
    parser.add_argument("--batches", default="1,1024,4096", help="marlax batch sizes")
    parser.add_argument("--steps", type=int, default=200, help="batched marlax steps per timed repeat")
    parser.add_argument("--python-steps", type=int, default=1000, help="reference steps per copy per repeat")
    parser.add_argument("--ref-max-batch", type=int, default=1, help="largest batch the reference loop runs")
    parser.add_argument("--repeats", type=int, default=5, help="timed repeats per contender (median kept)")
    common.add_output_arg(parser)
    args = parser.parse_args()
    worlds = common.parse_choices(parser, args.worlds, WORLDS, "worlds")
    import jax

    jax.config.update("jax_platforms", "cpu")
    load_start, ticks_start = common.load_average(), common.cpu_ticks()
    results: dict[str, dict] = {}
    for name in worlds:
        world = WORLDS[name]
        runs: dict[str, Callable[[], None]] = {}
        per_repeat: dict[str, int] = {}
        for batch in common.parse_ints(args.batches):
            runs[f"marlax_b{batch}"] = marlax_runner(world, batch, args.steps)
            per_repeat[f"marlax_b{batch}"] = batch * args.steps
            if batch <= args.ref_max_batch:
                runs[f"reference_b{batch}"] = reference_runner(name, world, batch, args.python_steps)
                per_repeat[f"reference_b{batch}"] = batch * args.python_steps
        first = {}
        for label, fn in runs.items():
            first[label] = round(common.timed(fn), 3)
            fn()
        load = common.load_average()
        times = common.round_robin(runs, args.repeats)
        entry = {
            label: {
                "steps_per_s": round(per_repeat[label] / common.median(ts), 1),
                "median_s": round(common.median(ts), 4),
                "times_s": [round(t, 4) for t in ts],
                "env_steps_per_repeat": per_repeat[label],
                "first_call_s": first[label],
            }
            for label, ts in times.items()
        }
        ref = entry.get("reference_b1", {}).get("steps_per_s")
        results[name] = {
            "marlax": f"{world['marlax_id']} {world['options']}",
            "reference": f"{world['package']} {world['reference']} (Python step loop)",
            "load_average": load,
            "contenders": entry,
            "ratios_to_reference_b1": {
                label: common.ratio(v["steps_per_s"], ref)
                for label, v in entry.items()
                if label.startswith("marlax")
            },
        }
        print(
            f"{name}: " + ", ".join(f"{k} {v['steps_per_s']:,.0f}/s" for k, v in entry.items()),
            file=sys.stderr,
        )
    result = {
        "benchmark": "grid_throughput",
        "unit": "env steps per second (one step of a batch of B environments counts B)",
        "settings": {
            "worlds": worlds,
            "batches": common.parse_ints(args.batches),
            "steps": args.steps,
            "python_steps": args.python_steps,
            "ref_max_batch": args.ref_max_batch,
            "repeats": args.repeats,
        },
        "machine": common.machine(),
        "load_average_start": load_start,
        "load_average_end": common.load_average(),
        "cpu_stolen_share": common.stolen_share(ticks_start),  # hypervisor share over the run
        "results": results,
        "notes": {
            "actions": "uniform over each agent's valid actions (marlax: action_mask; lbforaging: "
            "its _valid_actions; rware: every action is valid)",
            "first_call_s": "the untimed first repeat, which includes compilation for marlax",
        },
    }
    common.emit(result, common.result_path("grid_throughput", parser, args))


if __name__ == "__main__":
    main()
