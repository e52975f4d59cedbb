"""Report figures: learning curves per task, one colour per method, written with Agg.

Figures are meant to be read without the report's text: the title names the task
and what is plotted, the axes carry their units, step ticks read 100k / 1M, and
the legend says in words what the lines and the shading are.
"""

from __future__ import annotations

import dataclasses
import pathlib
from collections.abc import Mapping, Sequence

import numpy as np

# The learning-curve drawing is the run's own (its ``plots/``), shared with the study figures.
from marlax.experiment.plots import MAX_POINTS as MAX_POINTS
from marlax.experiment.plots import Curve as Curve
from marlax.experiment.plots import colours as colours
from marlax.experiment.plots import learning_curves as learning_curves
from marlax.experiment.plots import save_figure
from marlax.experiment.plots import steps_label as steps_label
from marlax.experiment.plots import thin as thin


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
