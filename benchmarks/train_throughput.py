"""Training throughput of IPPO on simple_spread with JaxMARL's baseline settings, for 1, 2 and 5 seeds.

The preset ``ippo_spread`` (16 envs x 128 steps per update, 4 epochs x 4
minibatches, 64x64 tanh MLPs, full parameter sharing, lr 2.5e-4 annealed,
1M env steps per seed) is built through the library API, exactly as
``marlax train`` builds it: ``runner.resolve`` -> ``runner.compile_trainer``
-> ``init`` and the chunk loop. Seeds are one ``vmap`` axis; with
``--devices N`` (XLA host devices, one per core) the runner decides how the
seeds use the devices (``runner.data_shards`` and ``compile_trainer``: seeds
sharded over the devices when they split evenly, else every seed trained
data-parallel); ``seed_slots`` and ``devices_used`` in the output say what it
chose.

Per seed count it reports: ahead-of-time compile time of the update chunk
(``chunk.lower(state, active).compile()``; one program serves the last,
shorter chunk too), the time of ``init`` (its compilation included), the
wall time of training after compilation, env steps per second
(all seeds together), the final training return (``episode_return`` averaged
over the last ``--last-updates`` updates), and the evaluation return of the
trained policy (``runner.evaluate``, sampled actions) beside uniform random
actions. Ratios compare the training time of S seeds with that of one seed.

``--load`` trains each seed count a second time (same compiled program, fresh
state) while ``--load-procs`` background processes keep cores busy with numpy
matmuls (bounded in time and killed at the end), and reports the slowdown.

    python benchmarks/train_throughput.py --seeds 1,2,5 --devices 2
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402


def train_loop(fn, state, lengths):
    """Run the compiled chunk for each length in turn; returns ``(state, episode_return [S, U], seconds)``."""
    import jax
    import numpy as np

    returns = []
    start = time.perf_counter()
    for length in lengths:
        state, metrics = fn(state, np.int32(length))
        returns.append(np.asarray(jax.device_get(metrics["episode_return"]))[:, :length])
    jax.block_until_ready(state)
    return state, np.concatenate(returns, axis=1), time.perf_counter() - start


def measure(args, seeds: int) -> dict:
    import jax
    import numpy as np

    from marlax.experiment import runner

    overrides = [f"train.total_steps={args.total_steps}", *args.set]
    config, preset = runner.resolve(args.preset, overrides, seeds=seeds)
    compiled = runner.compile_trainer(config)
    keys = runner.seed_keys(config, slots=compiled.slots)  # one key per seed slot (runner.seed_slots)
    start = time.perf_counter()
    state = jax.block_until_ready(compiled.start(keys))
    init_s = time.perf_counter() - start

    chunk = compiled.trainer.chunk_updates
    lengths = [chunk] * (config.num_updates // chunk)
    if config.num_updates % chunk:
        lengths.append(config.num_updates % chunk)
    start = time.perf_counter()
    fn = compiled.chunk.lower(state, np.int32(chunk)).compile()  # one program, also for the last chunk
    compile_s = time.perf_counter() - start

    load, ticks = common.load_average(), common.cpu_ticks()
    state, returns, train_s = train_loop(fn, state, lengths)
    stolen = common.stolen_share(ticks)
    env_steps = config.num_updates * config.algo.batch_steps * seeds
    last = returns[:seeds, -args.last_updates :]
    per_seed = [float(np.nanmean(r)) if np.isfinite(r).any() else math.nan for r in last]

    start = time.perf_counter()
    mode = "greedy" if config.train.eval_greedy else "sample"
    params = runner.real_seeds(config, state.params)
    trained = runner.evaluate(config, compiled.trainer, params, args.eval_episodes, mode)
    random = runner.evaluate(config, compiled.trainer, params, args.eval_episodes, "random")
    eval_s = time.perf_counter() - start
    sharding = compiled.sharding
    entry = {
        "seeds": seeds,
        "seed_slots": compiled.slots,
        "devices_used": 1 if sharding is None else len(sharding.device_set),
        "updates": config.num_updates,
        "chunk_updates": chunk,
        "env_steps_per_seed": config.num_updates * config.algo.batch_steps,
        "env_steps_total": env_steps,
        "compile_s": round(compile_s, 3),
        "init_s_with_compile": round(init_s, 3),
        "train_s": round(train_s, 3),
        "env_steps_per_s": round(env_steps / train_s, 1),
        "env_steps_per_s_all_slots": round(env_steps / seeds * compiled.slots / train_s, 1),
        "load_average": load,
        "cpu_stolen_share": stolen,
        "final_train_return_mean": round(float(np.nanmean(per_seed)), 4),
        "final_train_return_per_seed": [round(x, 4) for x in per_seed],
        "eval_mode": mode,
        "eval_episodes_per_seed": args.eval_episodes,
        "eval_return_mean": round(float(trained["return"].mean()), 4),
        "eval_return_per_seed": [round(float(x), 4) for x in trained["return"].mean(axis=1)],
        "random_return_mean": round(float(random["return"].mean()), 4),
        "eval_s_with_compile": round(eval_s, 3),
        "preset": preset,
    }
    if args.load:
        state = jax.block_until_ready(compiled.start(keys))
        with common.BusyLoad(args.load_procs, limit_s=3 * train_s + 60):
            loaded_avg = common.load_average()
            _, _, loaded_s = train_loop(fn, state, lengths)
        entry["under_load"] = {
            "busy_processes": args.load_procs,
            "train_s": round(loaded_s, 3),
            "env_steps_per_s": round(env_steps / loaded_s, 1),
            "slowdown": common.ratio(loaded_s, train_s),
            "load_average_at_start": loaded_avg,
            "load_average_at_end": common.load_average(),
        }
    return entry


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", default="1,2,5", help="comma-separated seed counts (each vmapped)")
    parser.add_argument("--total-steps", type=int, default=1_000_000, help="env steps per seed")
    parser.add_argument("--devices", type=int, default=1, help="XLA host devices to shard seeds over")
    parser.add_argument("--preset", default="ippo_spread", help="marlax preset")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="extra config override (repeatable), e.g. --set algo.lr=3e-4",
    )
    parser.add_argument("--last-updates", type=int, default=10, help="updates averaged for the final return")
    parser.add_argument("--eval-episodes", type=int, default=64, help="evaluation episodes per seed")
    parser.add_argument("--load", action="store_true", help="also train under background CPU load")
    parser.add_argument("--load-procs", type=int, default=1, help="busy processes for --load")
    parser.add_argument("--json-out", default=None, help="also write the JSON to this file")
    args = parser.parse_args()
    common.force_host_devices(args.devices, marlax_flags=True)
    import jax

    jax.config.update("jax_platforms", "cpu")
    load_start = common.load_average()
    results = []
    for seeds in common.parse_ints(args.seeds):
        entry = measure(args, seeds)
        results.append(entry)
        print(
            f"{seeds} seeds: compile {entry['compile_s']:.1f}s, train {entry['train_s']:.1f}s, "
            f"{entry['env_steps_per_s']:,.0f} steps/s, return {entry['final_train_return_mean']:.2f}, "
            f"eval {entry['eval_return_mean']:.2f} (random {entry['random_return_mean']:.2f})",
            file=sys.stderr,
        )
    base = next((e for e in results if e["seeds"] == 1), None)
    ratios = {}
    if base is not None:
        for e in results:
            if e["seeds"] != 1:
                ratios[f"train_time_{e['seeds']}_seeds/1_seed"] = common.ratio(e["train_s"], base["train_s"])
                ratios[f"throughput_{e['seeds']}_seeds/1_seed"] = common.ratio(
                    e["env_steps_per_s"], base["env_steps_per_s"]
                )
    result = {
        "benchmark": "train_throughput",
        "task": "IPPO, full parameter sharing, simple_spread 3 agents (JaxMARL baseline settings)",
        "settings": {
            "seeds": common.parse_ints(args.seeds),
            "total_steps": args.total_steps,
            "devices": args.devices,
            "preset": args.preset,
            "overrides": args.set,
            "last_updates": args.last_updates,
            "eval_episodes": args.eval_episodes,
            "load": args.load,
            "load_procs": args.load_procs if args.load else 0,
        },
        "machine": common.machine(),
        "load_average_start": load_start,
        "load_average_end": common.load_average(),
        "results": results,
        "ratios": ratios,
        "notes": {
            "seed_slots": "seed slots the runner trains (padding slots are discarded); devices_used: "
            "the devices its placement spans",
            "env_steps_per_s": "the requested seeds together, after compilation, host loop included; "
            "env_steps_per_s_all_slots counts the padding slots too",
            "cpu_stolen_share": "share of the machine's CPU time the hypervisor gave to other guests "
            "while training (from /proc/stat); high values mean a slowed run",
        },
    }
    common.emit(result, args.json_out)


if __name__ == "__main__":
    main()
