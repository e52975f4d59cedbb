"""Report figures: learning curves per task, one colour per method, written with Agg.

Figures are meant to be read without the report's text: the title names the task
and what is plotted, the axes carry their units, step ticks read 100k / 1M, and
the legend says in words what the lines and the shading are.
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


@dataclasses.dataclass(frozen=True)
class BlockSeries:
    """One method's per-block values: block ends ``[B]`` (updates) and mean and std ``[B]``."""

    method: str
    ends: np.ndarray
    mean: np.ndarray
    std: np.ndarray


def block_errorbars(
    path: pathlib.Path,
    title: str,
    series: Sequence[BlockSeries],
    palette: Mapping[str, str],
    xlabel: str,
    ylabel: str,
) -> None:
    """Plot each method's block means with ± 1 std error bars to ``path`` (PNG), methods side by
    side at each block so the bars do not hide each other."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8.4, 4.6), dpi=120)
    width = min((float(np.min(np.diff(s.ends))) for s in series if len(s.ends) > 1), default=1.0)
    for i, s in enumerate(series):
        shift = (i - (len(series) - 1) / 2) * 0.12 * width
        ax.errorbar(
            np.asarray(s.ends, float) + shift, s.mean, yerr=s.std, color=palette[s.method], marker="o",
            ms=4, lw=1.4, capsize=3, label=f"{s.method}: mean ± 1 std",
        )  # fmt: skip
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8, frameon=False)
    save_figure(fig, path)
