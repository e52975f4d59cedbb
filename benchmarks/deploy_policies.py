"""Greedy success and collisions of the deployed policies: the outbound and return presets of MAAC and PPO.

For each preset (``maac_outbound``, ``maac_return``, ``ppo_outbound``, ``ppo_return`` by default) the
script trains it as ``marlax train PRESET --quiet`` would (every seed the preset trains, one vmapped
program), or takes a run directory already trained (``--run PRESET=DIR``), then plays ``--episodes``
greedy episodes per seed in the preset's world, with its start and move noise (``runner.evaluate_policy``,
what ``marlax eval --greedy`` runs). Success and collision are per-episode events: an episode succeeded
if the world's ``success`` fired in one of its steps, collided if ``collision`` did (each ends the
episode). A seed meets the deployment bar when at least ``--bar`` of its episodes succeed and none
collides.

Reported per preset: the world options, the episodes and env steps each seed trained for, the wall
time of the whole training call (``train_wall_s``: compilation, the run's own final evaluation and
checkpoints included; on a shared machine an upper bound; null for a given run), the runner's own
``compile_s`` and ``train_s`` from the run's ``summary.json``, and per seed the successes,
collisions, success rate, mean greedy episode length and whether it meets the bar.

    python benchmarks/deploy_policies.py
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from typing import Any

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402

PRESETS = ("maac_outbound", "maac_return", "ppo_outbound", "ppo_return")


def parse_runs(parser: argparse.ArgumentParser, items: list[str]) -> dict[str, str]:
    """``["PRESET=DIR", ...]`` -> ``{preset: dir}``; an argparse error for any other form."""
    out = {}
    for item in items:
        if "=" not in item:
            parser.error(f"--run {item!r} must look like PRESET=DIR")
        name, folder = item.split("=", 1)
        out[name.strip()] = folder.strip()
    return out


def train(name: str, run_root: str) -> tuple[str, float]:
    """Train preset ``name`` into a fresh run directory under ``run_root``; ``(dir, wall seconds)``."""
    from marlax.experiment import runner
    from marlax.experiment.rundir import RunDir

    config, preset = runner.resolve(name)
    run = RunDir(os.path.join(run_root, f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"))
    begin = time.perf_counter()
    runner.train(config, run, preset, progress=False, log=lambda line: print(line, file=sys.stderr))
    return str(run.path), time.perf_counter() - begin


def trained_steps(run_dir: str) -> list[int]:
    """Environment steps each seed really took in training (the last ``env_steps`` of ``metrics.csv``)."""
    import pathlib

    from marlax.experiment.rundir import METRICS, read_csv

    last: dict[int, int] = {}
    for row in read_csv(pathlib.Path(run_dir) / METRICS):
        last[int(row["seed"])] = int(float(row["env_steps"]))
    return [last[s] for s in sorted(last)]


def evaluate(run_dir: str, episodes: int, bar: float) -> dict[str, Any]:
    """Greedy episodes per seed of the run's policy in its world; per-episode success and collision."""
    from marlax import policy
    from marlax.experiment import runner

    loaded = policy.load(run_dir)
    config = loaded.config
    world = runner.evaluation_world(config, loaded.env)
    res = runner.evaluate_policy(config, world, loaded.policy, loaded.params, episodes, "greedy")
    # The per-step indicators' episode means [S, B] are positive exactly when the event fired.
    success = res["success"] > 0
    collision = res["collision"] > 0
    seeds = []
    for s in range(config.train.seeds):
        rate = float(success[s].mean())
        collisions = int(collision[s].sum())
        seeds.append(
            {
                "seed": config.train.seed + s,
                "episodes": episodes,
                "successes": int(success[s].sum()),
                "collisions": collisions,
                "success_rate": round(rate, 4),
                "mean_length": round(float(res["length"][s].mean()), 2),
                "meets_bar": rate >= bar and collisions == 0,
            }
        )
    return {
        "algo": config.algo.name,
        "network": config.network.kind,
        "env": config.env.id,
        "options": dict(config.env.options),
        "eval_options": dict(config.train.eval_options),
        "seeds": config.train.seeds,
        "training_episodes_per_seed": _training_episodes(config),
        "training_env_steps_per_seed": trained_steps(run_dir),
        "per_seed": seeds,
        "all_seeds_meet_bar": all(s["meets_bar"] for s in seeds),
    }


def _training_episodes(config: Any) -> int | None:
    """Episodes each seed trained for: one per update for the linear learners (one world copy each);
    None for learners whose updates are fixed-length rollouts (their episode count varies)."""
    if config.algo.name in ("maac", "central_q", "hysteretic_q"):
        return config.num_updates * config.algo.num_envs
    return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--presets", default=",".join(PRESETS), help="comma-separated presets to measure")
    parser.add_argument(
        "--run",
        action="append",
        default=[],
        metavar="PRESET=DIR",
        help="evaluate this trained run directory for PRESET instead of training it (repeatable)",
    )
    parser.add_argument("--episodes", type=int, default=200, help="greedy episodes per seed")
    parser.add_argument("--bar", type=float, default=0.95, help="success rate a seed must reach")
    parser.add_argument(
        "--run-root", default="", help="where trained runs go (default: a new temporary folder)"
    )
    common.add_output_arg(parser)
    args = parser.parse_args()
    given = parse_runs(parser, args.run)
    names = common.parse_names(args.presets)

    from marlax import hostflags

    hostflags.configure()
    from marlax.experiment.rundir import SUMMARY, RunDir

    run_root = args.run_root or tempfile.mkdtemp(prefix="deploy_policies-")
    start_load = common.load_average()
    stolen_from = common.cpu_ticks()
    results = {}
    for name in names:
        if name in given:
            run_dir, wall = given[name], None
        else:
            run_dir, wall = train(name, run_root)
        record = evaluate(run_dir, args.episodes, args.bar)
        summary = RunDir(run_dir).read_json(SUMMARY)
        record.update(
            {
                "run_dir": run_dir,
                "train_wall_s": None if wall is None else round(wall, 1),
                "compile_s": summary.get("compile_seconds"),
                "train_s": summary.get("train_seconds"),
                "load_average": common.load_average(),
            }
        )
        results[name] = record
        print(name, record["per_seed"], file=sys.stderr)
    result = {
        "benchmark": "deploy_policies",
        "settings": {**vars(args), "run": given},
        "machine": common.machine(),
        "load_average_before": start_load,
        "load_average_after": common.load_average(),
        "cpu_stolen_share": common.stolen_share(stolen_from),
        "presets": results,
    }
    common.emit(result, common.result_path("deploy_policies", parser, args))


if __name__ == "__main__":
    main()
