"""Backward curriculum against forward-only learning on a sparse LBF task, at one short budget.

The world: ``lbf-v0`` on a 12x12 grid, 2 agents of level 1-2, one food item
that needs both of them (``force_coop``), 50 steps: its only reward is loading
that item, which random play from the world's resets rarely does. Demonstrations:
``--demos`` episodes of the ``collect`` script (``marlax demos record``). Both
runs train IPPO (preset ``ippo_lbf_8x8_2p_3f``'s learner, a feed-forward actor,
discount 0.95) for ``--steps`` environment steps per seed, ``--seeds`` seeds,
with the same seeds; one starts every episode at the world's reset, the other
under the backward curriculum (``curriculum.*`` as below). Both are evaluated
every ``--eval-every`` updates from the world's own resets (the curriculum
never touches evaluation): the sampled policy's return summed over agents
(1.0: the item loaded), mean over seeds.

Reported: each run's evaluation curve, its final evaluation, the env steps at
which it first reached ``--target``, wall and compile times, and for the
curriculum run its level, forward share and start distance at every logged update
(seed means).

    python benchmarks/curriculum_lbf.py
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402

WORLD = {"size": 12, "num_agents": 2, "num_food": 1, "force_coop": True, "max_steps": 50}
LEARNER = [
    "algo.gamma=0.95",
    "network.actor_gru=0",
    "train.eval_episodes=64",
]
CURRICULUM = ["curriculum.q=0.1", "curriculum.threshold=0.7", "curriculum.min_episodes=64"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=200_000, help="env steps per seed for each run")
    parser.add_argument("--seeds", type=int, default=2, help="seeds per run (vmapped)")
    parser.add_argument("--demos", type=int, default=64, help="demonstration episodes")
    parser.add_argument("--eval-every", type=int, default=20, help="updates between evaluations")
    parser.add_argument("--target", type=float, default=0.5, help="evaluation return counted as learned")
    common.add_output_arg(parser)
    args = parser.parse_args()
    common.force_host_devices(os.cpu_count() or 1, marlax_flags=True)

    import jax
    import numpy as np

    from marlax.envs.core import make
    from marlax.experiment import demos, runner
    from marlax.experiment.rundir import EVAL, METRICS, RunDir

    out: dict = {"machine": common.machine(), "world": {"id": "lbf-v0", **WORLD}, "settings": vars(args)}
    with tempfile.TemporaryDirectory() as tmp:
        demos_path = os.path.join(tmp, "demos.npz")
        start = time.perf_counter()
        options = [f"{k}={str(v).lower() if isinstance(v, bool) else v}" for k, v in WORLD.items()]
        out["demos"] = demos.record("lbf-v0", "script", args.demos, demos_path, options)
        out["demos"]["seconds"] = round(time.perf_counter() - start, 1)
        env_set = ["env.id=lbf-v0", "env.options=" + str(WORLD).replace("True", "true").replace("'", "")]
        common_set = [
            *env_set,
            *LEARNER,
            f"train.total_steps={args.steps}",
            f"train.eval_every={args.eval_every}",
        ]
        runs = {"forward": [], "curriculum": [f"curriculum.demos={demos_path}", *CURRICULUM]}
        for name, extra in runs.items():
            config, preset = runner.resolve("ippo_lbf_8x8_2p_3f", common_set + extra, seeds=args.seeds)
            make(config.env.id, **config.env.options)
            run = RunDir(os.path.join(tmp, name))
            start = time.perf_counter()
            summary = runner.train(config, run, preset, progress=False, log=lambda _: None)
            wall = time.perf_counter() - start
            evals = [r for r in run.read_rows(EVAL) if r["mode"] == "sample"]
            curve: dict[int, list[float]] = {}
            for r in evals:
                curve.setdefault(int(r["env_steps"]), []).append(float(r["return_mean"]))
            steps = sorted(curve)
            means = [float(np.mean(curve[s])) for s in steps]
            reached = next((s for s, m in zip(steps, means, strict=True) if m >= args.target), None)
            result = {
                "eval_env_steps": steps,
                "eval_return": [round(m, 4) for m in means],
                "final_return_mean": summary["eval_return_mean"],
                "final_return_per_seed": summary["eval_return_per_seed"],
                "steps_to_target": reached,
                "wall_seconds": round(wall, 1),
                "compile_seconds": summary.get("compile_seconds"),
            }
            if name == "curriculum":
                rows = run.read_rows(METRICS)
                per_update: dict[int, list[dict]] = {}
                for r in rows:
                    per_update.setdefault(int(r["update"]), []).append(r)
                every = max(1, len(per_update) // 20)
                keys = ("curriculum_level", "forward_share", "dist2goal", "backward_success")
                result["curriculum"] = {
                    "update": [u for u in sorted(per_update) if u % every == 0],
                    **{
                        k: [
                            round(float(np.nanmean([float(r[k]) for r in per_update[u]])), 3)
                            for u in sorted(per_update)
                            if u % every == 0
                        ]
                        for k in keys
                    },
                }
            out[name] = result
            print(f"{name}: final {result['final_return_mean']:.3f}, {wall:.0f} s", file=sys.stderr)
    out["jax_devices"] = len(jax.devices())
    out["load_average_end"] = common.load_average()
    common.emit(out, common.result_path("curriculum_lbf", parser, args))


if __name__ == "__main__":
    main()
