"""Policies trained in ``football-v0`` played in the real Google Research Football.

For each run in ``--runs`` (trained with ``marlax train --preset mappo_football_3v1`` or another
``football-v0`` run), ``--episodes`` episodes per seed of the sampled policy:

* in ``football-v0`` (:func:`marlax.experiment.runner.evaluate_policy`): the goal rate, the share of
  episodes with a goal;
* in GRF on the same scenario (:func:`marlax.interop.reference_eval.play`, what ``marlax eval RUN
  --in-reference`` plays), scored with GRF's scoring reward alone: an episode with a goal has a
  positive return;
* GRF's uniform random policy, as many episodes, for the floor.

Each entry gives the goal rates per seed and their means, the run's steps per seed and its training
time (from its ``summary.json``), and the ratio of GRF's goal rate to ``football-v0``'s.

    marlax train mappo_football_3v1 --run-dir runs/football_3v1
    python benchmarks/football_transfer.py --runs runs/football_3v1 \
        --json-out benchmarks/results/football_transfer.json
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", required=True, help="football-v0 run directories (comma-separated)")
    parser.add_argument("--episodes", type=int, default=100, help="episodes per seed in each world")
    common.add_output_arg(parser)
    args = parser.parse_args()
    load_start = common.load_average()

    import numpy as np

    from marlax import policy
    from marlax.experiment import runner
    from marlax.interop import reference_eval

    entries = []
    for run in common.parse_names(args.runs):
        loaded = policy.load(run)
        config = loaded.config
        if config.env.id != "football-v0":
            parser.error(f"{run} trained {config.env.id}, not football-v0")
        ours = runner.evaluate_policy(
            config, loaded.env, loaded.policy, loaded.params, args.episodes, "sample"
        )
        ours_rate = np.asarray(ours["goal_rate"], np.float64).mean(axis=1)  # [S]
        options = {**config.env.options, "rewards": "scoring"}  # a goal: a positive return
        seed = config.train.seed

        def grf(mode: str, options=options, loaded=loaded, seed=seed) -> np.ndarray:
            played = reference_eval.play(
                "football-v0", loaded.env, options, loaded.policy, loaded.params, args.episodes, mode, seed
            )
            return (played["return"] > 0).mean(axis=1)  # [S]

        theirs, random = grf("sample"), grf("random")
        summary = json.loads((pathlib.Path(run) / "summary.json").read_text())
        entry = {
            "run": os.path.basename(os.path.normpath(run)),
            "preset": loaded.preset,
            "scenario": config.env.options.get("scenario"),
            "env_steps_per_seed": loaded.update * config.algo.batch_steps,
            "train_s": summary.get("train_seconds"),
            "compile_s": summary.get("compile_seconds"),
            "seeds": int(ours_rate.shape[0]),
            "football_v0_goal_rate": round(float(ours_rate.mean()), 4),
            "football_v0_per_seed": [round(float(x), 4) for x in ours_rate],
            "grf_goal_rate": round(float(theirs.mean()), 4),
            "grf_per_seed": [round(float(x), 4) for x in theirs],
            "grf_random_goal_rate": round(float(random.mean()), 4),
            "grf_over_football_v0": common.ratio(float(theirs.mean()), float(ours_rate.mean())),
        }
        entries.append(entry)
        print(entry, file=sys.stderr)
    out = {
        "benchmark": "football_transfer",
        "episodes_per_seed": args.episodes,
        "runs": entries,
        "load_average_start": load_start,
        "load_average_end": common.load_average(),
        "machine": common.machine(),
    }
    common.emit(out, common.result_path("football_transfer", parser, args))


if __name__ == "__main__":
    main()
