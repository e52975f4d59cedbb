"""Learning curves with the spread across seeds shaded."""

from __future__ import annotations

import pathlib
from collections.abc import Mapping, Sequence

import numpy as np


def seed_curves(
    rows: Sequence[Mapping[str, float]], key: str = "episode_return"
) -> tuple[np.ndarray, np.ndarray]:
    """``(env_steps [U], values [S, U])`` from metrics rows (one per seed and update)."""
    seeds = sorted({int(r["seed"]) for r in rows})
    updates = sorted({int(r["update"]) for r in rows})
    index = {u: i for i, u in enumerate(updates)}
    values = np.full((len(seeds), len(updates)), np.nan)
    steps = np.zeros(len(updates))
    for r in rows:
        values[seeds.index(int(r["seed"])), index[int(r["update"])]] = r[key]
        steps[index[int(r["update"])]] = r["env_steps"]
    return steps, values


def learning_curve(
    rows: Sequence[Mapping[str, float]],
    path: pathlib.Path,
    title: str,
    key: str = "episode_return",
    random_return: float | None = None,
) -> None:
    """Plot mean ± std across seeds of ``key`` against environment steps to ``path`` (PNG): one run's
    curve, drawn as a study draws each method's (:func:`~marlax.analysis.figures.learning_curves`)."""
    from marlax.analysis.figures import Curve, colours, learning_curves

    steps, values = seed_curves(rows, key)
    method = "training return"
    learning_curves(path, title, [Curve(method, steps, values)], colours([method]), reference=random_return)
