"""Learning curves with the spread across seeds shaded: a run's ``plots/`` and the study figures
(:mod:`marlax.analysis.figures` draws its learning curves with these).

Figures are meant to be read without any text beside them: the title names the task and
what is plotted, the axes carry their units, step ticks read 100k / 1M, and the legend says
in words what the lines and the shading are.
"""

from __future__ import annotations

import dataclasses
import pathlib
import textwrap
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

MAX_POINTS = 200


@dataclasses.dataclass(frozen=True)
class Curve:
    """One method's curve: ``steps [U]`` and ``values [S, U]`` (one row per seed, NaN: no value);
    ``label`` names it in the legend (default: the method), ``linestyle`` tells apart several
    curves of one method (its colour)."""

    method: str
    steps: np.ndarray
    values: np.ndarray
    label: str = ""
    linestyle: str = "-"


def steps_label(x: float, _pos: object = None) -> str:
    """Tick text for a step count: 0, 500, 100k, 1.5M."""
    if abs(x) >= 1e6:
        return f"{x / 1e6:g}M"
    if abs(x) >= 1e3:
        return f"{x / 1e3:g}k"
    return f"{x:g}"


def colours(methods: Sequence[str]) -> dict[str, str]:
    """A fixed colour per method (its position in the study), the same in every figure."""
    palette = [
        "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd",
        "#8c564b", "#e377c2", "#17becf", "#7f7f7f", "#bcbd22",
    ]  # fmt: skip
    return {m: palette[i % len(palette)] for i, m in enumerate(methods)}


def thin(
    steps: np.ndarray, values: np.ndarray, max_points: int = MAX_POINTS
) -> tuple[np.ndarray, np.ndarray]:
    """At most ``max_points`` points: consecutive updates averaged in equal groups (NaNs ignored)."""
    if len(steps) <= max_points:
        return steps, values
    groups = np.array_split(np.arange(len(steps)), max_points)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a group in which no episode ended
        out = np.stack([np.nanmean(values[:, g], axis=1) for g in groups], axis=1)
    return np.array([steps[g].mean() for g in groups]), out


def learning_curves(
    path: pathlib.Path,
    title: str,
    curves: Sequence[Curve],
    palette: Mapping[str, str],
    ylabel: str = "episode return (sum over agents)",
    reference: float | None = None,
    reference_label: str = "uniform random policy",
) -> None:
    """Plot each curve's mean across seeds with ± std shaded to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch
    from matplotlib.ticker import FuncFormatter, MaxNLocator

    fig, ax = plt.subplots(figsize=(8.4, 4.6), dpi=120)
    handles = []
    for curve in curves:
        steps, values = thin(np.asarray(curve.steps, float), np.asarray(curve.values, float))
        if values.size == 0:
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            mean, std = np.nanmean(values, axis=0), np.nanstd(values, axis=0)
        keep = np.isfinite(mean)
        colour = palette[curve.method]
        seeds = values.shape[0]
        (line,) = ax.plot(
            steps[keep], mean[keep], color=colour, lw=1.8, ls=curve.linestyle,
            label=f"{curve.label or curve.method} (mean of {seeds} seed{'s' if seeds != 1 else ''})",
        )  # fmt: skip
        ax.fill_between(steps[keep], (mean - std)[keep], (mean + std)[keep], color=colour, alpha=0.18, lw=0)
        handles.append(line)
    if reference is not None and np.isfinite(reference):
        handles.append(ax.axhline(reference, color="grey", ls="--", lw=1.2, label=reference_label))
    handles.append(Patch(color="grey", alpha=0.25, label="shaded: ± 1 std across seeds"))
    ax.xaxis.set_major_locator(MaxNLocator(nbins=6))
    ax.xaxis.set_major_formatter(FuncFormatter(steps_label))
    ax.set_xlabel("environment steps per seed")
    ax.set_ylabel(ylabel)
    ax.set_title(textwrap.fill(title, 64), fontsize=10)  # wrapped: long task titles overflowed the canvas
    ax.grid(alpha=0.3)
    ax.legend(handles=handles, loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8, frameon=False)
    save_figure(fig, path)


def save_figure(fig: Any, path: pathlib.Path) -> None:
    """Write ``fig`` to ``path`` (PNG) atomically and close it."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, bbox_inches="tight")  # legends placed below their axes stay on the canvas
    plt.close(fig)
    tmp.replace(path)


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
    curve, drawn as a study draws each method's (:func:`learning_curves`)."""
    steps, values = seed_curves(rows, key)
    method = "training return"
    learning_curves(path, title, [Curve(method, steps, values)], colours([method]), reference=random_return)
