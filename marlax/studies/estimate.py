"""How long a study will take: steps times a per-run cost measured on a reference machine,
scaled to this machine once some of the study's runs have finished here.

A study file's ``reference`` section holds, per run label, the environment steps
per second (all seeds together, from the start of the run to its end less
compilation, so evaluation is included) and a compile time per run, both measured
by running the quick budget on the reference machine it names. A run's estimate is
``compile_seconds + remaining steps / rate``; a run without a rate of its own takes
the mean rate of its task's runs. Once runs of the study have finished in its
directory, their recorded wall seconds against their estimates give a factor for
this machine (the median ratio), which then scales every estimate.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Sequence

from marlax.experiment.rundir import METRICS
from marlax.experiment.studydir import StudyDir
from marlax.studies.plan import Planned
from marlax.studies.spec import Reference


def trained_steps(study: StudyDir, planned: Planned) -> int:
    """Steps of the run already trained (all seeds), from its ``metrics.csv`` (0 if none)."""
    rows = study.run(planned.job.label).read_rows(METRICS)
    if not rows or planned.config is None:
        return 0
    try:
        per_seed = max(int(float(r["env_steps"])) for r in rows)
    except (KeyError, ValueError):
        return 0
    return min(per_seed * planned.config.train.seeds, planned.env_steps)


def _rate(planned: Planned, reference: Reference, everyone: Sequence[Planned]) -> float | None:
    rate = reference.steps_per_second.get(planned.job.label)
    if rate:
        return rate
    same = [reference.steps_per_second.get(p.job.label) for p in everyone if p.job.task == planned.job.task]
    known = [r for r in same if r]
    return statistics.fmean(known) if known else None


def run_seconds(
    planned: Planned, reference: Reference, everyone: Sequence[Planned], steps: int | None = None
) -> float | None:
    """Estimated wall seconds of ``planned`` on the reference machine (``steps`` left to train;
    default all of them), or None without a rate."""
    rate = _rate(planned, reference, everyone)
    if rate is None or planned.config is None:
        return None
    left = planned.env_steps if steps is None else steps
    return reference.compile_seconds + left / rate


def machine_factor(study: StudyDir, planned: Sequence[Planned], reference: Reference) -> float | None:
    """Median of (recorded wall seconds / reference estimate) over runs that finished here (each
    with the steps its last attempt trained, as ``status.json`` records them)."""
    status = study.status()
    ratios = []
    for p in planned:
        entry = status.get(p.job.label, {})
        seconds, steps = entry.get("seconds"), entry.get("steps")
        if entry.get("state") != "finished" or not seconds or not steps:
            continue
        predicted = run_seconds(p, reference, planned, int(steps))
        if predicted:
            ratios.append(seconds / predicted)
    return statistics.median(ratios) if ratios else None


def study_seconds(
    study: StudyDir, todo: Sequence[Planned], reference: Reference, everyone: Sequence[Planned]
) -> tuple[float | None, str]:
    """``(seconds, basis)``: the time the runs ``todo`` still need, and what the figure rests on."""
    factor = machine_factor(study, everyone, reference)
    total = 0.0
    for p in todo:
        seconds = run_seconds(p, reference, everyone, p.env_steps - trained_steps(study, p))
        if seconds is None:
            return None, "no reference cost for some runs"
        total += seconds
    if factor is not None and math.isfinite(factor):
        return total * factor, f"reference costs scaled by this machine's {factor:.2f}x from finished runs"
    where = f" on {reference.machine}" if reference.machine else ""
    return total, f"per-run costs measured{where}"
