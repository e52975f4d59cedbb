"""Aggregate statistics across seeds: mean, std, interquartile mean and its bootstrap interval.

The interquartile mean (IQM) is the mean of the middle 50% of the scores
(``scipy.stats.trim_mean`` cutting 25% at each end, as rliable's ``aggregate_iqm``;
with fewer than 4 scores nothing is cut and it is the mean). Its 95% confidence
interval is a percentile interval of a stratified bootstrap: each replicate
resamples, with replacement, the runs of every task separately (a single task is a
single stratum) and recomputes the IQM of all resampled scores together. The
generator is seeded, so a report computed twice from the same runs is the same.

rliable itself (1.2.0) is not used: its ``arch`` dependency fails to import with
the pandas 3 this project's environment holds.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from scipy.stats import trim_mean

BOOTSTRAP_REPS = 20_000
CONFIDENCE = 0.95
SEED = 0


@dataclasses.dataclass(frozen=True)
class Summary:
    """Mean, (population) std, IQM and its confidence interval of some scores."""

    n: int
    mean: float
    std: float
    iqm: float
    low: float
    high: float


def iqm(scores: np.ndarray, axis: int | None = None) -> np.ndarray | float:
    """Interquartile mean along ``axis`` (all scores when None)."""
    return trim_mean(scores, proportiontocut=0.25, axis=axis)


def stratified_bootstrap(
    strata: Sequence[Sequence[float]],
    reps: int = BOOTSTRAP_REPS,
    confidence: float = CONFIDENCE,
    seed: int = SEED,
) -> tuple[float, float]:
    """Percentile interval of the IQM of ``strata`` (the scores of each task), resampling every
    stratum on its own."""
    arrays = [np.asarray(s, dtype=float) for s in strata if len(s)]
    if not arrays:
        return math.nan, math.nan
    rng = np.random.default_rng(seed)
    samples = np.concatenate([a[rng.integers(0, len(a), size=(reps, len(a)))] for a in arrays], axis=1)
    stats = iqm(samples, axis=1)
    tail = (1.0 - confidence) / 2.0 * 100.0
    low, high = np.percentile(stats, [tail, 100.0 - tail])
    return float(low), float(high)


def summarise(strata: Sequence[Sequence[float]], reps: int = BOOTSTRAP_REPS) -> Summary:
    """:class:`Summary` of the scores of one or more strata (NaNs dropped)."""
    clean = [[float(x) for x in s if math.isfinite(float(x))] for s in strata]
    scores = np.asarray([x for s in clean for x in s], dtype=float)
    if scores.size == 0:
        return Summary(0, math.nan, math.nan, math.nan, math.nan, math.nan)
    low, high = stratified_bootstrap(clean, reps=reps)
    return Summary(int(scores.size), float(scores.mean()), float(scores.std()), float(iqm(scores)), low, high)
