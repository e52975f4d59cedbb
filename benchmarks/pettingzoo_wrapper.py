"""Steps per second of marlax worlds behind the PettingZoo wrapper, against the references' own Python loops.

One environment, stepped from Python one step at a time, as a PettingZoo or Gymnasium
user steps it. Three worlds, each with three contenders:

* ``reference``: the reference package's own environment in its Python loop: mpe2 1.2.0
  ``simple_spread_v4.parallel_env()`` (3 agents, 25 cycles), lbforaging 2.0.0
  ``Foraging-8x8-2p-3f-v3`` and rware 2.0.0 ``rware-tiny-2ag-v2`` (Gymnasium envs, actions
  as a list);
* ``marlax_pettingzoo``: ``marlax.interop.pettingzoo.parallel_env`` of the matching marlax
  world (``simple_spread-v4``, ``lbf-v0`` and ``rware-v0`` with the reference's settings),
  actions as a dict, observations, rewards, flags and infos (action masks for LBF) as dicts;
* ``marlax_host_loop``: the wrapper's own compiled step called directly with an action
  array and one ``device_get`` per step, no dicts: the least a host-stepped marlax world can
  cost, so ``marlax_pettingzoo / marlax_host_loop`` is what the wrapper's Python adds.

Every contender plays the same pre-drawn uniform random actions (over each agent's whole
action set: LBF turns an unavailable action into a no-op in both implementations) and
resets when an episode ends. Compilation is excluded: each contender runs once untimed
(``first_call_s``, which includes marlax's compilation). Then every repeat times each
contender once, alternating, and the figure is the median. Load averages
(``os.getloadavg``) are recorded at the start, per world and at the end.

    python benchmarks/pettingzoo_wrapper.py            # about a minute
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable
from typing import Any

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402

WORLDS: dict[str, dict[str, Any]] = {
    "simple_spread": {
        "marlax_id": "simple_spread-v4",
        "options": {"num_agents": 3, "local_ratio": 0.5, "max_cycles": 25},
        "reference": "mpe2 simple_spread_v4.parallel_env(N=3, local_ratio=0.5, max_cycles=25)",
    },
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
        "reference": "lbforaging Foraging-8x8-2p-3f-v3 (gymnasium)",
        "gym_id": "Foraging-8x8-2p-3f-v3",
        "package": "lbforaging",
    },
    "rware": {
        "marlax_id": "rware-v0",
        "options": {"layout": "tiny", "num_agents": 2, "request_queue_size": 2, "max_steps": 500},
        "reference": "rware rware-tiny-2ag-v2 (gymnasium)",
        "gym_id": "rware-tiny-2ag-v2",
        "package": "rware",
    },
}


def draw_actions(sizes: list[int], steps: int, seed: int = 0):
    """``[steps, N]`` int32 uniform random actions, agent ``i`` in ``0..sizes[i]-1``."""
    import numpy as np

    rng = np.random.default_rng(seed)
    return np.stack([rng.integers(0, n, size=steps) for n in sizes], axis=1).astype(np.int32)


def reference_runner(name: str, world: dict, actions) -> Callable[[], None]:
    rows = actions.tolist()  # Python ints, as a Python user hands them over
    if name == "simple_spread":
        from mpe2 import simple_spread_v4

        env = simple_spread_v4.parallel_env(N=3, local_ratio=0.5, max_cycles=25)
        env.reset(seed=0)
        agents = list(env.possible_agents)

        def run() -> None:
            for row in rows:
                env.step(dict(zip(agents, row, strict=True)))
                if not env.agents:
                    env.reset()

        return run

    import gymnasium as gym
    import numpy as np

    __import__(world["package"])  # registers the reference's ids with gymnasium
    env = gym.make(world["gym_id"], disable_env_checker=True)
    env.reset(seed=0)

    def run_gym() -> None:
        for row in rows:
            _, _, terminated, truncated, _ = env.step(row)
            if np.any(terminated) or np.any(truncated):  # a flag or a per-agent list of flags
                env.reset()

    return run_gym


def marlax_runners(world: dict, actions) -> dict[str, Callable[[], None]]:
    import jax
    import numpy as np

    from marlax.interop.pettingzoo import parallel_env

    par = parallel_env(world["marlax_id"], **world["options"])
    par.reset(seed=0)
    agents = list(par.possible_agents)
    rows = actions.tolist()

    def run_pettingzoo() -> None:
        for row in rows:
            par.step(dict(zip(agents, row, strict=True)))
            if not par.agents:
                par.reset()

    # The wrapper's own compiled programs, called without it.
    programs = par._programs
    n, d, a = programs.n, programs.d, programs.a
    flags_at = n * d + (n * a if programs.masked else 0) + n
    key, state, _ = programs.reset(jax.random.PRNGKey(0))
    carry = [key, state]

    def run_host_loop() -> None:
        key, state = carry
        for t in range(actions.shape[0]):
            key, state, packed = programs.step(key, state, actions[t])
            flat = np.asarray(jax.device_get(packed))
            if flat[flags_at] or flat[flags_at + 1]:
                key, state, _ = programs.reset(key)
        carry[:] = [key, state]

    return {"marlax_pettingzoo": run_pettingzoo, "marlax_host_loop": run_host_loop}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--worlds", default="simple_spread,lbf,rware", help="of simple_spread,lbf,rware")
    parser.add_argument("--steps", type=int, default=3000, help="steps per contender per timed repeat")
    parser.add_argument("--repeats", type=int, default=7, help="timed repeats per contender (median kept)")
    common.add_output_arg(parser)
    args = parser.parse_args()
    worlds = common.parse_choices(parser, args.worlds, WORLDS, "worlds")
    import jax

    jax.config.update("jax_platforms", "cpu")
    import marlax

    load_start, ticks_start = common.load_average(), common.cpu_ticks()
    results: dict[str, Any] = {}
    for name in worlds:
        world = WORLDS[name]
        spec = marlax.make(world["marlax_id"], **world["options"]).spec
        actions = draw_actions(list(spec.action_sizes), args.steps)
        runs = {"reference": reference_runner(name, world, actions), **marlax_runners(world, actions)}
        first = {label: round(common.timed(fn), 3) for label, fn in runs.items()}
        load = common.load_average()
        times = common.round_robin(runs, args.repeats)
        entry = {
            label: {
                "steps_per_s": round(args.steps / common.median(ts), 1),
                "median_s": round(common.median(ts), 4),
                "times_s": [round(t, 4) for t in ts],
                "first_call_s": first[label],
            }
            for label, ts in times.items()
        }
        rate = {label: v["steps_per_s"] for label, v in entry.items()}
        results[name] = {
            "marlax": f"{world['marlax_id']} {world['options']}",
            "reference": world["reference"],
            "load_average": load,
            "contenders": entry,
            "ratios": {
                "marlax_pettingzoo/reference": common.ratio(rate["marlax_pettingzoo"], rate["reference"]),
                "marlax_host_loop/reference": common.ratio(rate["marlax_host_loop"], rate["reference"]),
                "marlax_pettingzoo/marlax_host_loop": common.ratio(
                    rate["marlax_pettingzoo"], rate["marlax_host_loop"]
                ),
            },
        }
        print(f"{name}: " + ", ".join(f"{k} {v:,.0f}/s" for k, v in rate.items()), file=sys.stderr)
    result = {
        "benchmark": "pettingzoo_wrapper",
        "unit": "steps per second of one environment stepped from Python",
        "settings": {"worlds": worlds, "steps": args.steps, "repeats": args.repeats},
        "machine": common.machine(),
        "load_average_start": load_start,
        "load_average_end": common.load_average(),
        "cpu_stolen_share": common.stolen_share(ticks_start),
        "results": results,
        "notes": {
            "actions": "the same pre-drawn uniform random actions over each agent's whole action set "
            "for every contender",
            "first_call_s": "the untimed first repeat, which includes compilation for marlax",
        },
    }
    common.emit(result, common.result_path("pettingzoo_wrapper", parser, args))


if __name__ == "__main__":
    main()
