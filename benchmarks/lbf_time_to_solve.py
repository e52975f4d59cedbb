"""Wall time for marlax to solve level-based foraging 8x8, 2 agents, 3 food (eval return >= 0.9).

The world is ``lbf-v0`` with the settings of lbforaging's
``Foraging-8x8-2p-3f-v3`` (levels 1..2, whole-grid sight, 50-step limit);
the learner and its hyperparameters come from the preset
``ippo_lbf_8x8_2p_3f`` plus any ``--set`` overrides. Seeds (``--seeds``, 3 by
default) are one vmapped program. After every compiled chunk of
``--chunk-updates`` updates the policy of every seed plays
``--eval-episodes`` episodes (``runner.evaluator``, what ``runner.evaluate``
runs, compiled once); the clock stops when the mean over
seeds of the evaluation return (summed over agents; 1.0 means all food
loaded) reaches ``--threshold``.

``--mode greedy`` (the default, the criterion EPyMARL reports) takes the most
likely action; ``--mode sample`` draws actions from the policy. Greedy play can
deadlock in this world: two agents that both try to enter one cell, or one that
tries to enter the cell of an agent waiting to load, stay where they are, see
the same observation again and repeat the same action until the time limit.
The preset's short discount (0.7) makes such waiting costly, which is what
lifts greedy returns from about 0.5 (discount 0.99) towards sampled ones, and
the preset's GRU actor lets greedy play remember that it is stuck.
``--watch-other-mode`` also evaluates the other mode after every chunk, off
the clock.

Reported: wall time to the threshold counting everything after the imports
(building, compiling, training, evaluating), the compile times on their own,
env steps per seed used, the return per seed at every evaluation, and the
load average. ``--compile-cache DIR`` turns on JAX's persistent cache (a
second run with the same settings then skips most compilation; the first
run's figure is the cold one).

    python benchmarks/lbf_time_to_solve.py
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ThreadPoolExecutor

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402

PRESET = "ippo_lbf_8x8_2p_3f"


def main() -> None:
    process_start = time.perf_counter()
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--preset", default=PRESET, help="marlax preset")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="config override (repeatable), e.g. --set algo.lr=1e-3",
    )
    parser.add_argument("--seeds", type=int, default=3, help="seeds trained together (vmapped)")
    parser.add_argument("--threshold", type=float, default=0.9, help="mean eval return over seeds to reach")
    parser.add_argument("--eval-episodes", type=int, default=32, help="episodes per seed per evaluation")
    parser.add_argument(
        "--mode",
        default="greedy",
        choices=("greedy", "sample"),
        help="how the policy acts in the evaluations that stop the clock",
    )
    parser.add_argument(
        "--watch-other-mode",
        action="store_true",
        help="also evaluate the other mode after every chunk (its time is off the clock)",
    )
    parser.add_argument(
        "--chunk-updates",
        type=int,
        default=10,
        help="updates between evaluations (0: the config's train.chunk_updates)",
    )
    parser.add_argument("--max-wall-s", type=float, default=600.0, help="give up after this many seconds")
    parser.add_argument(
        "--devices", type=int, default=0, help="XLA host devices for the seeds (0: one per core)"
    )
    parser.add_argument("--compile-cache", default=None, help="persistent compilation cache folder")
    common.add_output_arg(parser)
    args = parser.parse_args()
    common.force_host_devices(args.devices, marlax_flags=True)
    import jax
    import numpy as np

    from marlax.experiment import config as cfg
    from marlax.experiment import runner

    jax.config.update("jax_platforms", "cpu")
    if args.compile_cache:
        jax.config.update("jax_compilation_cache_dir", args.compile_cache)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    imported = time.perf_counter()
    load_start, ticks_start = common.load_average(), common.cpu_ticks()

    config, preset = runner.resolve(args.preset, args.set, seeds=args.seeds)
    compiled = runner.build_compiled(config, args.chunk_updates or None)
    learner = compiled.learner
    chunk = learner.chunk_updates
    keys = runner.seed_keys(config, slots=compiled.slots)  # one key per seed slot (runner.seed_slots)
    eval_keys = runner.seed_keys(config, runner.EVAL_SEED_OFFSET, slots=compiled.slots)

    def timed_compile(fn, *specs):
        start = time.perf_counter()
        return fn.lower(*specs).compile(), time.perf_counter() - start

    def evaluator(mode, params):
        return timed_compile(runner.evaluator(learner, args.eval_episodes, mode), params, eval_keys)

    start = time.perf_counter()
    # As `marlax train` does (runner.prepare): the chunk and the evaluator compile in threads while
    # the main thread compiles and builds the initial state; each program's own time is reported,
    # and compile_s is the wall time of the whole phase.
    with ThreadPoolExecutor(max_workers=2) as pool:
        spec = compiled.state_spec(keys)
        chunk_job = pool.submit(timed_compile, compiled.chunk, spec, np.int32(chunk))
        eval_job = pool.submit(evaluator, args.mode, spec.params)
        init_fn, compile_init_s = timed_compile(compiled.init, keys)
        state = init_fn(keys)
        if compiled.placement is not None:  # what Compiled.start does
            state = jax.device_put(state, compiled.placement)
        (chunk_fn, compile_chunk_s), (eval_fn, compile_eval_s) = chunk_job.result(), eval_job.result()
    compile_s = time.perf_counter() - start
    other = "sample" if args.mode == "greedy" else "greedy"
    excluded_s = 0.0  # time spent on the side evaluation, kept off the clock
    if args.watch_other_mode:
        start = time.perf_counter()
        other_fn, _ = evaluator(other, state.params)
        excluded_s += time.perf_counter() - start

    curve = []
    done = 0
    solved_at = None
    train_s = eval_s = 0.0
    while done + chunk <= config.num_updates:
        start = time.perf_counter()
        state, metrics = chunk_fn(state, np.int32(chunk))
        train_return = np.asarray(metrics["episode_return"])[: args.seeds]  # [S, U], NaN: no episode ended
        train_s += time.perf_counter() - start
        done += chunk
        start = time.perf_counter()
        per_seed = np.asarray(eval_fn(state.params, eval_keys)["return"])[: args.seeds].mean(axis=1)  # [S]
        eval_s += time.perf_counter() - start
        now = time.perf_counter() - imported - excluded_s
        point = {
            "env_steps_per_seed": done * config.algo.batch_steps,
            "wall_s": round(now, 3),
            "eval_return_mean": round(float(per_seed.mean()), 4),
            "eval_return_per_seed": [round(float(x), 4) for x in per_seed],
            "train_return_mean": round(float(np.nanmean(train_return)), 4),
        }
        line = (
            f"{point['env_steps_per_seed']:>9} steps/seed {now:6.1f}s  {args.mode} {per_seed.mean():.3f} "
            f"{np.round(per_seed, 3).tolist()}  train {point['train_return_mean']:.3f}"
        )
        if args.watch_other_mode:
            start = time.perf_counter()
            side = np.asarray(other_fn(state.params, eval_keys)["return"])[: args.seeds]
            point[f"{other}_return_mean"] = round(float(side.mean()), 4)
            excluded_s += time.perf_counter() - start
            line += f"  {other} {point[f'{other}_return_mean']:.3f}"
        curve.append(point)
        print(line, file=sys.stderr)
        if per_seed.mean() >= args.threshold:
            solved_at = point
            break
        if now > args.max_wall_s:
            break

    last = curve[-1] if curve else None
    result = {
        "benchmark": "lbf_time_to_solve",
        "task": "lbf-v0 as Foraging-8x8-2p-3f-v3: evaluation return (sum over agents) mean over seeds >= "
        "threshold",
        "settings": {
            "preset": preset,
            "overrides": args.set,
            "seeds": args.seeds,
            "threshold": args.threshold,
            "mode": args.mode,
            "eval_episodes": args.eval_episodes,
            "chunk_updates": chunk,
            "devices": len(jax.devices()),
            "seed_slots": compiled.slots,
            "compile_cache": args.compile_cache,
            "config": {
                "env": config.env.options,
                "algo": cfg.to_dict(config.algo),
                "network": cfg.to_dict(config.network),
                "sharing": config.sharing.scheme,
                "total_steps": config.train.total_steps,
            },
        },
        "machine": common.machine(),
        "load_average_start": load_start,
        "load_average_end": common.load_average(),
        "cpu_stolen_share": common.stolen_share(ticks_start),  # hypervisor share over the run
        "solved": solved_at is not None,
        "wall_s_to_threshold": solved_at["wall_s"] if solved_at else None,
        "wall_s_including_imports": round(solved_at["wall_s"] + (imported - process_start), 3)
        if solved_at
        else None,
        "env_steps_per_seed_used": last["env_steps_per_seed"] if last else 0,
        "eval_mode": args.mode,
        "final_eval_return_per_seed": last["eval_return_per_seed"] if last else None,
        "final_eval_return_mean": last["eval_return_mean"] if last else None,
        "compile_s": round(compile_s, 3),
        "compile_init_s": round(compile_init_s, 3),
        "compile_chunk_s": round(compile_chunk_s, 3),
        "compile_eval_s": round(compile_eval_s, 3),
        "train_s": round(train_s, 3),
        "eval_s": round(eval_s, 3),
        "curve": curve,
    }
    common.emit(result, common.result_path("lbf_time_to_solve", parser, args))


if __name__ == "__main__":
    main()
