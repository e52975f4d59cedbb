"""MAT beside MAPPO at the same budget: final returns (and SMAX win rates), seeds, steps, wall time.

Both learners train through the runner as ``marlax train`` builds them (``runner.resolve`` ->
``runner.train``, each seed set one vmapped program), on the same worlds, with the same
environments per update, rollout length, learning rate and number of environment steps:

* ``simple_spread``: ``simple_spread-v3`` with 3 agents (a shared reward; evaluation reports the
  sum of the agents' returns);
* ``smax_3m``: JaxMARL's SMAX 3m through marlax's adapter (``jaxmarl/SMAX-3m``, 40-step limit,
  as ``tests/interop/test_smax_learning.py`` builds it; needs ``pip install "marlax[jaxmarl]"``),
  where evaluation also reports the win rate.

The contenders:

* ``mat``: ``algo.name=mat network.kind=mat`` with MAT's defaults (one block, width 64, one
  head; Huber value loss, value normalisation, one minibatch) but ``--mat-epochs`` epochs;
* ``mappo``: ``algo.name=ppo algo.critic=centralised algo.normalize_values=true`` (the
  ``mappo_*`` presets), 64x64 MLPs, full sharing, its default 4 epochs and ``--minibatches``.

Wall time is the runner's whole call (compilation included, reported apart as
``compile_seconds``). Final evaluation: ``--eval-episodes`` sampled episodes per seed. The
figures are small-budget ones, meant to show the two side by side, not the papers' results.

    python benchmarks/mat_vs_mappo.py
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402

TASKS = {
    "simple_spread": ["env.id=simple_spread-v3"],
    "smax_3m": ["env.id=jaxmarl/SMAX-3m", "env.options.max_steps=40"],
}
LEARNERS = {
    "mat": ["algo.name=mat", "network.kind=mat"],
    "mappo": ["algo.name=ppo", "algo.critic=centralised", "algo.normalize_values=true"],
}


def overrides(task: str, learner: str, args: argparse.Namespace) -> list[str]:
    steps = args.spread_steps if task == "simple_spread" else args.smax_steps
    extra = (
        [f"algo.update_epochs={args.mat_epochs}", "algo.num_minibatches=1"]
        if learner == "mat"
        else [f"algo.num_minibatches={args.minibatches}"]
    )
    return [
        *TASKS[task],
        *LEARNERS[learner],
        *extra,
        f"algo.num_envs={args.num_envs}",
        f"algo.num_steps={args.num_steps}",
        f"algo.lr={args.lr}",
        f"train.total_steps={steps}",
        f"train.eval_episodes={args.eval_episodes}",
        "sharing.scheme=full",
    ]


def train_one(task: str, learner: str, args: argparse.Namespace) -> dict:
    from marlax.experiment import runner
    from marlax.experiment.rundir import EVAL, RunDir

    settings = overrides(task, learner, args)
    config, preset = runner.resolve(None, settings, seeds=args.seeds)
    with tempfile.TemporaryDirectory() as folder:
        run = RunDir(os.path.join(folder, "run"))
        start = time.perf_counter()
        summary = runner.train(config, run, preset, progress=False, log=lambda _: None)
        wall = time.perf_counter() - start
        final = [
            r for r in run.read_rows(EVAL) if r["phase"] == "final" and r["mode"] == summary["eval_mode"]
        ]
        random_rows = [r for r in run.read_rows(EVAL) if r["phase"] == "final" and r["mode"] == "random"]
    out = {
        "overrides": settings,
        "seeds": [config.train.seed + s for s in range(config.train.seeds)],
        "updates": summary["updates"],
        "env_steps_per_seed": summary["env_steps_per_seed"],
        "eval_mode": summary["eval_mode"],
        "eval_episodes_per_seed": config.train.eval_episodes,
        "return_mean": round(summary["eval_return_mean"], 3),
        "return_std": round(summary["eval_return_std"], 3),
        "return_per_seed": [round(x, 3) for x in summary["eval_return_per_seed"]],
        "random_return_mean": round(summary["random_return_mean"], 3),
        "wall_seconds": round(wall, 1),
        "compile_seconds": summary.get("compile_seconds"),
        "train_seconds": summary.get("train_seconds"),
    }
    if final and "win_rate" in final[0]:  # SMAX: the share of evaluation episodes won, per seed
        wins = [float(r["win_rate"]) for r in final]
        out["win_rate_per_seed"] = [round(v, 3) for v in wins]
        out["win_rate_mean"] = round(sum(wins) / len(wins), 3)
        out["random_win_rate_mean"] = round(
            sum(float(r["win_rate"]) for r in random_rows) / len(random_rows), 3
        )
    print(f"{task} {learner}: return {out['return_mean']} ({wall:.0f} s)", file=sys.stderr, flush=True)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--tasks", default="simple_spread,smax_3m", help="comma-separated: " + ",".join(TASKS)
    )
    parser.add_argument(
        "--seeds", type=int, default=2, help="seeds per learner and task (one vmapped program)"
    )
    parser.add_argument("--spread-steps", type=int, default=40960, help="environment steps per seed, spread")
    parser.add_argument("--smax-steps", type=int, default=40960, help="environment steps per seed, SMAX 3m")
    parser.add_argument("--num-envs", type=int, default=32, help="environments per seed (both learners)")
    parser.add_argument("--num-steps", type=int, default=32, help="rollout length per update (both learners)")
    parser.add_argument("--lr", type=float, default=3e-3, help="Adam learning rate (both learners)")
    parser.add_argument("--mat-epochs", type=int, default=5, help="MAT's epochs (its paper: 5, 10 or 15)")
    parser.add_argument("--minibatches", type=int, default=2, help="MAPPO's minibatches per epoch")
    parser.add_argument("--eval-episodes", type=int, default=64, help="final evaluation episodes per seed")
    common.add_output_arg(parser)
    args = parser.parse_args()
    tasks = common.parse_choices(parser, args.tasks, TASKS, "task")
    common.force_host_devices(0, marlax_flags=True)
    load_start, ticks = common.load_average(), common.cpu_ticks()
    results: dict[str, dict] = {}
    for task in tasks:
        results[task] = {learner: train_one(task, learner, args) for learner in LEARNERS}
    common.emit(
        {
            "benchmark": "mat_vs_mappo",
            "results": results,
            "machine": common.machine(),
            "load_average_start": load_start,
            "load_average_end": common.load_average(),
            "stolen_share": common.stolen_share(ticks),
        },
        common.result_path("mat_vs_mappo", parser, args),
    )


if __name__ == "__main__":
    main()
