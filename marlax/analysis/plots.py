"""Learning curves with the spread across seeds shaded."""

from __future__ import annotations

import pathlib
import warnings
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
    """Plot mean ± std across seeds of ``key`` against environment steps to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps, values = seed_curves(rows, key)
    with warnings.catch_warnings():  # updates in which no episode ended are NaN for every seed
        warnings.simplefilter("ignore", RuntimeWarning)
        mean, std = np.nanmean(values, axis=0), np.nanstd(values, axis=0)
    fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
    ax.plot(steps, mean, label=f"mean of {values.shape[0]} seeds")
    ax.fill_between(steps, mean - std, mean + std, alpha=0.3, label="± std across seeds")
    if random_return is not None:
        ax.axhline(random_return, color="grey", linestyle="--", label="uniform random policy")
    ax.set_xlabel("environment steps (per seed)")
    ax.set_ylabel("episode return (sum over agents)")
    ax.set_title(title)
    ax.legend(loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp)
    plt.close(fig)
    tmp.replace(path)
