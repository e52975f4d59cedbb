"""Per-seed metrics of a run, recomputed from its CSV files.

``eval.csv`` has one row per seed and evaluation: ``mode`` (greedy, sample or
random), ``phase`` (``train`` for the periodic evaluations during training,
``final`` for the one at the end), ``update``, ``env_steps``, ``episodes``,
``return_mean``, ``return_std``, and one column per scalar the world reports in
``info`` (coverage, deliveries, captures, episode length, ...). Rows of runs
written before periodic evaluation existed have no ``phase``: they are final.

Metrics (all per seed, from the trained policy's rows except ``random_return``):

* ``final_return``: the final evaluation's mean return;
* ``max_return``: the highest mean return of any evaluation, periodic or final;
* ``auc``: the area under the evaluation curve (trapezoid over env steps)
  divided by the step range, i.e. the curve's average height; the curve is the
  periodic evaluations followed by the final one (the runner leaves the last
  periodic evaluation to the final one), and a run without periodic ones has none;
* ``random_return``: the uniform random policy's final evaluation return (the
  same episodes' keys as the trained policy's final evaluation);
* ``world:KEY``: the final evaluation's value of the world metric ``KEY``;
  ``world`` in a table stands for every world metric the runs report.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy.integrate import trapezoid

from marlax.envs.core import METRIC_KINDS, metric_kinds
from marlax.errors import MarlaxError
from marlax.experiment.rundir import EVAL, METRICS, SUMMARY, RunDir, float_rows

# eval.csv columns that are bookkeeping, not world metrics
EVAL_COLUMNS = ("seed", "mode", "phase", "update", "env_steps", "episodes", "return_mean", "return_std")
RANDOM = "random"
BASE_METRICS = {
    "final_return": "final return",
    "max_return": "best return during training",
    "auc": "area under the curve / step range",
    "random_return": "uniform random policy (final evaluation)",
}
WORLD = "world"


def check_metric(name: str) -> None:
    """Raise :class:`MarlaxError` unless ``name`` is a metric a table may hold."""
    if name in BASE_METRICS or name == WORLD or (name.startswith("world:") and len(name) > 6):
        return
    raise MarlaxError(f"unknown report metric {name!r}; allowed: {', '.join(BASE_METRICS)}, world, world:KEY")


# Metrics of a baseline rather than of a method: shown beside the methods' but never ranked.
BASELINES = ("random_return",)


def metric_title(name: str, kinds: Mapping[str, str] | None = None) -> str:
    """A column title for metric ``name``; a world metric says its kind (``kinds``: ``{key: kind}``,
    :data:`marlax.envs.core.METRIC_KINDS`; a key not in it is a per-step mean)."""
    if name.startswith("world:"):
        key = name[6:]
        kind = METRIC_KINDS[(kinds or {}).get(key, "mean")]
        return f"final {key.replace('_', ' ')} ({kind})"
    return BASE_METRICS[name]


def world_kinds(runs: Sequence[RunData]) -> dict[str, str]:
    """``{world metric: kind}`` of the worlds the runs trained in (their ``env.id``)."""
    out: dict[str, str] = {}
    for run in runs:
        env_id = (run.config.get("env") or {}).get("id")
        if not isinstance(env_id, str):
            continue
        try:
            kinds = metric_kinds(env_id)
        except (MarlaxError, ImportError):  # a world this installation cannot import
            continue
        for key, kind in kinds.items():
            out.setdefault(key, kind)
    return out


@dataclasses.dataclass(frozen=True)
class EvalRow:
    """One parsed ``eval.csv`` row."""

    seed: int
    mode: str
    phase: str
    env_steps: float
    values: Mapping[str, float]


@dataclasses.dataclass
class RunData:
    """What a run directory holds, parsed: config, summary, metrics rows, evaluation rows."""

    path: pathlib.Path
    config: dict[str, Any]
    summary: dict[str, Any]
    metrics: list[dict[str, float]]
    evals: list[EvalRow]

    @property
    def finished(self) -> bool:
        return bool(self.summary.get("finished"))

    @property
    def seeds(self) -> list[int]:
        return sorted({int(r["seed"]) for r in self.metrics} | {r.seed for r in self.evals})


def _number(text: Any) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def parse_eval(rows: Sequence[Mapping[str, str]]) -> list[EvalRow]:
    """Parse ``eval.csv`` rows; rows without ``phase`` are final ones."""
    out = []
    for row in rows:
        values = {k: _number(v) for k, v in row.items() if k not in ("seed", "mode", "phase")}
        out.append(
            EvalRow(
                seed=int(float(row["seed"])),
                mode=row.get("mode") or "sample",
                phase=row.get("phase") or "final",
                env_steps=_number(row.get("env_steps")),
                values=values,
            )
        )
    return out


def load(path: str | pathlib.Path) -> RunData:
    """Read the run directory at ``path``."""
    run = RunDir(path)
    config = run.config() if run.is_run() else {}
    return RunData(
        run.path,
        config,
        run.read_json(SUMMARY),
        float_rows(run.read_rows(METRICS)),
        parse_eval(run.read_rows(EVAL)),
    )


def trained_mode(run: RunData) -> str | None:
    """The trained policy's evaluation mode (greedy preferred over sample), or None."""
    modes = {r.mode for r in run.evals if r.mode != RANDOM}
    if not modes:
        return None
    return "greedy" if "greedy" in modes else sorted(modes)[0]


def world_keys(run: RunData) -> list[str]:
    """The world metrics (extra ``eval.csv`` columns) of the run, in column order."""
    keys: list[str] = []
    for row in run.evals:
        keys.extend(k for k in row.values if k not in EVAL_COLUMNS and k not in keys)
    return keys


def _rows(run: RunData, mode: str | None, phase: str | None = None) -> list[EvalRow]:
    return [r for r in run.evals if r.mode == mode and (phase is None or r.phase == phase)]


def _by_seed(rows: Sequence[EvalRow], key: str) -> dict[int, list[EvalRow]]:
    out: dict[int, list[EvalRow]] = {}
    for row in rows:
        if math.isfinite(row.values.get(key, math.nan)):
            out.setdefault(row.seed, []).append(row)
    return out


def auc(steps: Sequence[float], values: Sequence[float]) -> float:
    """Trapezoid area under ``values`` over ``steps``, divided by the step range (NaN for fewer
    than two distinct steps)."""
    order = np.argsort(np.asarray(steps, dtype=float), kind="stable")
    x = np.asarray(steps, dtype=float)[order]
    y = np.asarray(values, dtype=float)[order]
    if len(x) < 2 or x[-1] <= x[0]:
        return math.nan
    return float(trapezoid(y, x) / (x[-1] - x[0]))


def per_seed(run: RunData, metric: str) -> dict[int, float]:
    """``{seed: value}`` of ``metric`` for the trained policy (seeds without data are left out)."""
    check_metric(metric)
    mode = trained_mode(run)
    if metric.startswith("world:"):
        key = metric[6:]
        return {s: rows[-1].values[key] for s, rows in _by_seed(_rows(run, mode, "final"), key).items()}
    if metric in ("final_return", "random_return"):
        rows = _by_seed(_rows(run, mode if metric == "final_return" else RANDOM, "final"), "return_mean")
        return {s: r[-1].values["return_mean"] for s, r in rows.items()}
    if metric == "max_return":
        rows = _by_seed(_rows(run, mode), "return_mean")
        return {s: max(x.values["return_mean"] for x in r) for s, r in rows.items()}
    if metric == "auc":
        steps, values = eval_curve(run)
        seeds = sorted({r.seed for r in _rows(run, mode, "train")})
        out = {s: auc(steps, values[i]) for i, s in enumerate(seeds)}
        return {s: v for s, v in out.items() if math.isfinite(v)}
    raise MarlaxError(f"metric {metric!r} is not a per-seed metric")


def random_value(run: RunData, metric: str) -> float:
    """The uniform random policy's mean (over seeds) of the column behind ``metric`` (NaN if none)."""
    key = metric[6:] if metric.startswith("world:") else "return_mean"
    found = [r.values.get(key, math.nan) for r in _rows(run, RANDOM, "final")]
    values = [v for v in found if math.isfinite(v)]
    return float(np.mean(values)) if values else math.nan


def eval_curve(run: RunData, column: str = "return_mean") -> tuple[np.ndarray, np.ndarray]:
    """``(env_steps [U], values [S, U])`` of ``column`` (the mean return, or a world metric) in the
    periodic evaluations and the final one, one row per seed with periodic evaluations (NaN where
    a seed lacks one); empty without periodic ones."""
    mode = trained_mode(run)
    periodic = _rows(run, mode, "train")
    seeds = sorted({r.seed for r in periodic})
    rows = [*periodic, *(r for r in _rows(run, mode, "final") if r.seed in seeds)]
    steps = sorted({r.env_steps for r in rows if math.isfinite(r.env_steps)})
    values = np.full((len(seeds), len(steps)), np.nan)
    for r in rows:
        if math.isfinite(r.env_steps):
            values[seeds.index(r.seed), steps.index(r.env_steps)] = r.values.get(column, math.nan)
    return np.asarray(steps, dtype=float), values


def train_curve(run: RunData) -> tuple[np.ndarray, np.ndarray]:
    """``(env_steps [U], episode returns [S, U])`` of training (metrics.csv), NaN where none ended."""
    from marlax.experiment.plots import seed_curves

    if not run.metrics:
        return np.zeros(0), np.zeros((0, 0))
    return seed_curves(run.metrics)


@dataclasses.dataclass(frozen=True)
class Blocks:
    """A training metric per block of consecutive updates, pooled over seeds: the blocks' first
    and last updates ``[B]`` and the mean and std ``[B]`` of the metric over the block's rows."""

    first: np.ndarray
    last: np.ndarray
    mean: np.ndarray
    std: np.ndarray


def block_stats(run: RunData, metric: str, size: int) -> Blocks:
    """``metric`` (a ``metrics.csv`` column) per block of ``size`` updates: the mean and std over
    every row of the block, all seeds pooled (with one seed: the spread over the block's updates,
    as a per-100-episode figure shows it when an update is an episode). Rows without a value (NaN:
    no episode ended in that update) are left out; a last, partial block is kept."""
    pooled: dict[int, list[float]] = {}
    for row in run.metrics:
        value = row.get(metric, math.nan)
        if math.isfinite(value):
            pooled.setdefault((int(row["update"]) - 1) // size, []).append(value)
    blocks = sorted(pooled)
    last_update = max((int(r["update"]) for r in run.metrics), default=0)
    return Blocks(
        np.array([b * size + 1 for b in blocks], dtype=int),
        np.array([min((b + 1) * size, last_update) for b in blocks], dtype=int),
        np.array([np.mean(pooled[b]) for b in blocks], dtype=float),
        np.array([np.std(pooled[b]) for b in blocks], dtype=float),
    )
