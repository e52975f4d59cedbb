"""Run and study directories with known metrics, written without training."""

from __future__ import annotations

import json
import pathlib
from collections.abc import Mapping, Sequence

from marlax.experiment.rundir import RunDir


def fake_run(
    path: pathlib.Path,
    final: Sequence[float],
    curve: Mapping[int, Sequence[float]] | None = None,
    random: float = -10.0,
    world: Mapping[str, Sequence[float]] | None = None,
    mode: str = "greedy",
    phases: bool = True,
    steps_per_update: int = 100,
    preset: str = "fake",
) -> RunDir:
    """A finished run: seeds 0..S-1 with final returns ``final``, periodic returns ``curve``
    (``{env_steps: [per seed]}``), a random policy at ``random``, world metrics ``world``
    (``{key: [per seed]}``); ``phases=False`` writes eval.csv as runs did before periodic
    evaluation (no phase or update columns)."""
    run = RunDir(path)
    run.create({"preset": preset, "env": {"id": "simple_spread-v3"}})
    seeds = range(len(final))
    updates = 4
    metrics = [
        {
            "seed": s,
            "update": u,
            "env_steps": u * steps_per_update,
            "episode_return": float(final[s] * u / updates),
        }
        for s in seeds
        for u in range(1, updates + 1)
    ]
    run.write_rows("metrics.csv", metrics)
    rows = []
    last = updates * steps_per_update
    for steps, values in sorted((curve or {}).items()):
        for s in seeds:
            update = steps // steps_per_update
            rows.append(
                {"seed": s, "mode": mode, "phase": "train", "update": update, "env_steps": steps,
                 "episodes": 8, "return_mean": values[s], "return_std": 1.0,
                 **{key: per_seed[s] * steps / (updates * steps_per_update)
                    for key, per_seed in (world or {}).items()}}
            )  # fmt: skip
    for which, value in ((mode, None), ("random", random)):
        for s in seeds:
            row = {"seed": s, "mode": which}
            if phases:
                row.update(phase="final", update=updates, env_steps=last)
            row.update(episodes=8, return_mean=final[s] if value is None else value, return_std=1.0)
            for key, per_seed in (world or {}).items():
                row[key] = per_seed[s] if value is None else 0.0
            rows.append(row)
    run.write_rows("eval.csv", rows)
    run.write_json(
        "summary.json",
        {
            "finished": True,
            "seeds": len(final),
            "env_steps_per_seed": last,
            "compile_seconds": 1.5,
            "train_seconds": 2.0,
            "env_steps_per_second": 1000.0,
        },
    )
    return run


def fake_study(
    path: pathlib.Path,
    runs: Mapping[tuple[str, str], dict],
    tasks: Mapping[str, str],
    failed: Mapping[tuple[str, str], str] | None = None,
    metrics: Sequence[str] = ("final_return", "max_return", "auc"),
) -> pathlib.Path:
    """A study directory: ``runs[(task, method)]`` are :func:`fake_run` keyword arguments; runs
    in ``failed`` (``{(task, method): reason}``) have no directory and a recorded reason."""
    methods = list(dict.fromkeys(m for _, m in [*runs, *(failed or {})]))
    jobs = []
    status = {}
    for (task, method), kwargs in runs.items():
        label = f"{task}-{method}".lower().replace(" ", "-")
        fake_run(path / "runs" / label, **kwargs)
        jobs.append(
            {"label": label, "task": task, "method": method, "preset": "fake", "overrides": [], "seeds": 3}
        )
        status[label] = {"state": "finished"}
    for (task, method), reason in (failed or {}).items():
        label = f"{task}-{method}".lower().replace(" ", "-")
        jobs.append(
            {"label": label, "task": task, "method": method, "preset": "fake", "overrides": [], "seeds": 3}
        )
        status[label] = {"state": "failed", "reason": reason}
    record = {
        "name": "fake",
        "description": "a study with known metrics",
        "budget": "quick",
        "budget_changes": ["train.total_steps: 1,000 -> 400"],
        "quick_minutes": 1,
        "tasks": dict(tasks),
        "methods": methods,
        "jobs": jobs,
        "evaluation": {"episodes": 8, "greedy": True, "periodic": 2},
        "report": {"tables": [{"title": "Returns", "metrics": list(metrics)}], "curves": "eval"},
        "commit": "abc123",
        "machine": {"cpu": "Test CPU", "cores": 2, "usable_cores": 2, "jax": "0.0"},
    }
    (path / "study.json").write_text(json.dumps(record))
    (path / "status.json").write_text(json.dumps(status))
    return path
