"""SAC's training throughput on the tracking task beside IPPO's, in one run, and what checkpoints cost.

The task is the tracking study's cooperative setting (``marlax reproduce tracking``): the
``tracking_world`` preset (simple_tag-v4, 4 predators, 2 prey, no obstacles, 100-step episodes,
two forces in [-1, 1] as actions, 64x64 networks) with the prey scripted (uniformly random), the
4 predators sharing one parameter set, one seed. Contenders, timed in turn every round
(``--repeats`` rounds, medians reported):

* ``sac``: the ``sac_tracking`` preset (32 worlds x 1 step per update, one gradient step of 256
  transitions per update, a 100k-transition buffer); the timed chunks start after the buffer
  holds ``learning_starts`` transitions, so every timed update includes its gradient step;
* ``ippo``: the ``ppo_tracking`` preset with the same scripted prey and shared parameters (PPO's
  defaults otherwise: 16 worlds x 100 steps, 4 epochs x 4 minibatches).

Env steps per second count the steps collected, updates included (``--steps`` per chunk, rounded
to whole updates). Then the SAC state is checkpointed as the runner does (orbax, synchronous), with
and without the replay buffer (``algo.checkpoint_buffer``), ``--repeats`` times each, beside the
buffer's size and the time one chunk of training takes.

    python benchmarks/sac_throughput.py
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402

PRESETS = {"sac": "sac_tracking", "ppo": "ppo_tracking"}
# What both contenders share: the study's cooperative task (scripted random prey), shared parameters.
TASK = {
    "env": {"options": {"scripted": [4, 5], "script": "random"}},
    "sharing": {"scheme": "full"},
    "train": {"seeds": 1},
}


def config_for(name: str, steps: int):
    from marlax.experiment import config as cfg
    from marlax.experiment import presets

    data = cfg.merge(presets.load(PRESETS[name]), TASK)
    config = cfg.from_dict(data)
    updates = max(1, steps // config.algo.batch_steps)
    data = cfg.merge(
        data, {"train": {"chunk_updates": updates, "total_steps": 1000 * updates * config.algo.batch_steps}}
    )
    return cfg.from_dict(data)


def contender(name: str, steps: int):
    """Compile ``name``'s chunk, warm it up, and return ``(run one chunk, facts, compiled, state)``."""
    import jax
    import numpy as np

    from marlax.experiment import runner

    config = config_for(name, steps)
    compiled = runner.build_compiled(config)
    keys = runner.seed_keys(config)
    start = time.perf_counter()
    state = compiled.start(keys)
    chunk = compiled.chunk.lower(compiled.state_spec(keys), np.int32(config.chunk_updates)).compile()
    compile_s = time.perf_counter() - start
    active = np.int32(config.chunk_updates)
    warm = -(-getattr(config.algo, "learning_starts", 0) // steps) + 1  # past the buffer's fill
    for _ in range(warm):
        state, _ = chunk(state, active)
    jax.block_until_ready(state)
    holder = {"state": state}

    def run() -> None:
        holder["state"], metrics = chunk(holder["state"], active)
        jax.block_until_ready(metrics)

    facts = {
        "compile_s": round(compile_s, 3),
        "updates_per_chunk": config.chunk_updates,
        "env_steps_per_chunk": config.chunk_updates * config.algo.batch_steps,
    }
    return run, facts, compiled, holder


def checkpoint_costs(state, repeats: int) -> dict:
    """Seconds per synchronous save with the buffer and without it (what ``algo.checkpoint_buffer
    = false`` saves), and the bytes each checkpoint holds."""
    from marlax.experiment.checkpoint import Checkpoints

    out = {}
    for label, tree in (("with_buffer", state), ("without_buffer", state.replace(buffer=None))):
        folder = pathlib.Path(tempfile.mkdtemp()) / "checkpoints"
        checkpoints = Checkpoints(folder)
        times = [
            common.timed(lambda i=i, c=checkpoints, tree=tree: c.save(i + 1, tree)) for i in range(repeats)
        ]
        checkpoints.close()
        size = sum(f.stat().st_size for f in (folder / str(repeats)).rglob("*") if f.is_file())
        out[label] = {"save_s_median": round(common.median(times), 4), "bytes": size}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--steps", type=int, default=8192, help="env steps per timed chunk")
    parser.add_argument("--repeats", type=int, default=3, help="rounds (medians reported)")
    common.add_output_arg(parser)
    args = parser.parse_args()
    import jax

    runs, facts, held = {}, {}, {}
    for name in ("sac", "ppo"):
        run, info, compiled, holder = contender(name, args.steps)
        runs[name], facts[name], held[name] = run, info, (compiled, holder)
    load = common.load_average()
    times = common.round_robin(runs, args.repeats)
    results = {}
    for name, seconds in times.items():
        median = common.median(seconds)
        results[name] = {
            **facts[name],
            "chunk_s": [round(s, 4) for s in seconds],
            "env_steps_per_second": round(facts[name]["env_steps_per_chunk"] / median, 1),
        }
    holder = held["sac"][1]
    costs = checkpoint_costs(holder["state"], args.repeats)
    buffer_bytes = sum(x.nbytes for x in jax.tree_util.tree_leaves(holder["state"].buffer))
    sac = config_for("sac", args.steps)
    result = {
        "benchmark": "sac_throughput",
        "presets": PRESETS,
        "task": {
            "env": {"id": sac.env.id, "options": sac.env.options},
            "network": {"actor_hidden": list(sac.network.actor_hidden)},
            "sharing": TASK["sharing"],
            "train": TASK["train"],
        },
        "gamma": sac.algo.gamma,
        "results": {"sac": results["sac"], "ippo": results["ppo"]},
        "sac_over_ippo_steps_per_second": common.ratio(
            results["sac"]["env_steps_per_second"], results["ppo"]["env_steps_per_second"]
        ),
        "checkpoint": {
            **costs,
            "buffer_bytes": buffer_bytes,
            "sac_chunk_s_median": round(common.median(times["sac"]), 4),
        },
        "load_average_before": load,
        "load_average_after": common.load_average(),
        "machine": common.machine(),
    }
    common.emit(result, common.result_path("sac_throughput", parser, args))


if __name__ == "__main__":
    main()
