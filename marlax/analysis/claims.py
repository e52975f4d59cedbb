"""Claims checked against a study's runs: a plain statement of whether the runs agree.

Each claim (``report.claims``, see :mod:`marlax.studies.report_spec`) holds checks
that compare the mean ± std across seeds of a metric between runs, named by
``[task, method]``. A claim *agrees* when every check that could be computed holds
and *disagrees* when one fails; a check whose runs are not in the study's budget
(or not finished yet) is reported as such, and a claim none of whose checks could
be computed says "not run in this budget". Numbers are the population std across
seeds, as in the tables; ``step_time`` is µs per environment step (one value per
run, from ``summary.json``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from marlax.analysis import metrics as m
from marlax.analysis.tables import number

STEP_TIME = "step_time"
AGREES, DISAGREES, NOT_RUN = "agrees", "disagrees", "not run in this budget"
NOT_FINISHED = "not finished"
PENDING = "not computed yet (its runs have not finished)"


def step_time(run: m.RunData) -> float:
    """µs of wall time per environment step (all seeds' steps; training chunks only)."""
    rate = float(run.summary.get("env_steps_per_second") or math.nan)
    return 1e6 / rate if math.isfinite(rate) and rate > 0 else math.nan


def values(run: m.RunData, metric: str) -> list[float]:
    """The run's values of ``metric``: one per seed, or the single ``step_time``."""
    if metric == STEP_TIME:
        value = step_time(run)
        return [value] if math.isfinite(value) else []
    per_seed = m.per_seed(run, metric)
    return [per_seed[s] for s in sorted(per_seed)]


@dataclasses.dataclass(frozen=True)
class Stat:
    """Mean and population std across seeds of one run's metric."""

    mean: float
    std: float

    def text(self) -> str:
        return f"{number(self.mean)} ± {number(self.std)}"


# (task, method) -> the finished run, or a reason it is missing ("not run in this budget" or
# "not finished")
Lookup = Callable[[str, str], "m.RunData | str"]


def stat(run: m.RunData, metric: str) -> Stat | None:
    found = values(run, metric)
    return Stat(float(np.mean(found)), float(np.std(found))) if found else None


@dataclasses.dataclass(frozen=True)
class Outcome:
    """One check's result: ``held`` (None: not computed; ``pending``: because a run of the
    study has not finished) and its statement."""

    held: bool | None
    text: str
    pending: bool = False


def _get(lookup: Lookup, point: Sequence[str], metric: str, titles: Mapping[str, str]):
    task, method = point
    where = f"{method} on {titles.get(task, task)}"
    run = lookup(task, method)
    if isinstance(run, str):
        return None, f"{where}: {run}"
    found = stat(run, metric)
    if found is None:
        return None, f"{where}: no {metric} in its files"
    return found, where


def check(
    spec: Mapping[str, Any], lookup: Lookup, titles: Mapping[str, str], methods: Sequence[str]
) -> Outcome:
    """Evaluate one check (its JSON form from ``study.json``)."""
    kind, metric = spec["kind"], spec.get("metric") or "max_return"
    if kind == "best":
        return _best(spec, lookup, titles, methods, metric)
    a, where_a = _get(lookup, spec["a"], metric, titles)
    b, where_b = _get(lookup, spec["b"], spec.get("than_metric") or metric, titles)
    if spec.get("than_metric"):  # the points' metrics differ: name each
        where_a, where_b = f"{where_a} ({metric})", f"{where_b} ({spec['than_metric']})"
    if a is None or b is None:
        why = [w for s, w in ((a, where_a), (b, where_b)) if s is None]
        return Outcome(None, "; ".join(why), any(w.endswith(NOT_FINISHED) for w in why))
    if kind == "below":
        held = a.mean + a.std < b.mean - b.std
        rule = "below (± 1 std ranges apart)" if held else "not below (± 1 std ranges overlap or above)"
        return Outcome(held, f"{where_a} {a.text()} is {rule} {where_b} {b.text()}")
    if kind == "at_least":
        held = a.mean >= b.mean - b.std
        rule = "at least" if held else "below"
        bound = number(b.mean - b.std)
        return Outcome(held, f"{where_a} {a.text()} is {rule} the mean - std {bound} of {where_b} {b.text()}")
    low, high = spec["between"]
    ratio = a.mean / b.mean if b.mean else math.nan
    held = bool(low <= ratio <= high)
    inside = "within" if held else "outside"
    return Outcome(
        held,
        f"{where_a} / {where_b} {metric}: {number(a.mean)} / {number(b.mean)} = {number(ratio)}, "
        f"{inside} [{low:g}, {high:g}]",
    )


def _best(spec, lookup: Lookup, titles, methods: Sequence[str], metric: str) -> Outcome:
    method = spec["method"]
    tasks = spec.get("tasks") or list(titles)
    among = spec.get("among") or list(methods)
    verdicts, missing, pending = [], [], False
    for task in tasks:
        run = lookup(task, method)
        if isinstance(run, str):
            missing.append(titles.get(task, task))
            pending = pending or run == NOT_FINISHED
            continue
        mine = stat(run, metric)
        others = {}
        for other in among:
            found = lookup(task, other)
            if not isinstance(found, str) and (s := stat(found, metric)) is not None:
                others[other] = s
        if mine is None or len(others) < 2:
            missing.append(titles.get(task, task))
            continue
        best_method = max(others, key=lambda k: others[k].mean)
        held = mine.mean + mine.std >= others[best_method].mean
        how = "best" if best_method == method else ("tied" if held else f"behind {best_method}")
        verdicts.append(
            (held, f"{titles.get(task, task)}: {how} ({mine.text()}; best {others[best_method].text()})")
        )
    if not verdicts:
        return Outcome(None, f"{method}: no task with it and another method finished", pending)
    held = sum(h for h, _ in verdicts)
    text = f"{method} best or within one std of the best on {held} of {len(verdicts)} tasks: "
    text += "; ".join(t for _, t in verdicts)
    if missing:
        text += f" (not run: {', '.join(missing)})"
    return Outcome(all(h for h, _ in verdicts), text)


def verdict(outcomes: Sequence[Outcome]) -> str:
    """``agrees``, ``disagrees``, ``not run in this budget`` or, when a run that would decide it
    has not finished, ``not computed yet`` for a claim's check outcomes."""
    computed = [o.held for o in outcomes if o.held is not None]
    if not computed:
        return PENDING if any(o.pending for o in outcomes) else NOT_RUN
    return AGREES if all(computed) else DISAGREES


FEW_SEEDS = 3
"""Below this many seeds a verdict says it rests on few seeds: it is a measurement, not the paper's
claim settled."""


def steps_per_seed(run: m.RunData) -> float:
    """The env steps each seed of ``run`` trained (its last evaluation's count)."""
    steps = [e.env_steps for e in run.evals if math.isfinite(e.env_steps)]
    return max(steps) if steps else math.nan


def _count(x: float) -> str:
    """``400``, ``120k``, ``1.5M``: an env-step count as the budgets state them."""
    for scale, unit in ((1e6, "M"), (1e3, "k")):
        if x >= scale:
            return f"{x / scale:.3g}{unit}"
    return f"{x:.0f}"


def basis(runs: Sequence[m.RunData], budget: str | None) -> str:
    """What a verdict rests on: the budget, the steps per seed and the seeds of the runs it read
    (``"quick budget, 120k steps per seed, 2 seeds (few)"``)."""
    if not runs:
        return ""
    steps = sorted({steps_per_seed(r) for r in runs if math.isfinite(steps_per_seed(r))})
    seeds = sorted({len(r.seeds) for r in runs})
    parts = [f"{budget} budget"] if budget else []
    if steps:
        low, high = _count(steps[0]), _count(steps[-1])
        parts.append(f"{low if low == high else f'{low}-{high}'} steps per seed")
    few = " (few: a measurement, not the claim settled)" if seeds[0] < FEW_SEEDS else ""
    count = str(seeds[0]) if len(seeds) == 1 else f"{seeds[0]}-{seeds[-1]}"
    parts.append(f"{count} seed{'s' if seeds[-1] != 1 else ''}{few}")
    return ", ".join(parts)


def evaluate(
    claims: Sequence[Mapping[str, Any]],
    lookup: Lookup,
    titles: Mapping[str, str],
    methods: Sequence[str],
    budget: str | None = None,
) -> list[dict[str, Any]]:
    """Each claim checked: ``{"claim", "verdict", "partly", "basis", "checks": [{"held", "text"}]}``
    (``basis``: :func:`basis` of the runs its checks read, empty without a verdict; ``partly``:
    some checks could not be computed). What ``claims.json`` beside a report holds."""
    out = []
    for claim in claims:
        read: dict[str, m.RunData] = {}

        def recording(task: str, method: str, read: dict[str, m.RunData] = read) -> m.RunData | str:
            found = lookup(task, method)
            if not isinstance(found, str):
                read[str(found.path)] = found
            return found

        outcomes = [check(c, recording, titles, methods) for c in claim["checks"]]
        result = verdict(outcomes)
        decided = result in (AGREES, DISAGREES)
        out.append(
            {
                "claim": claim["claim"],
                "verdict": result,
                "partly": decided and any(o.held is None for o in outcomes),
                "basis": basis(list(read.values()), budget) if decided else "",
                "checks": [{"held": o.held, "text": o.text} for o in outcomes],
            }
        )
    return out


def section(checked: Sequence[Mapping[str, Any]]) -> list[str]:
    """Markdown lines of :func:`evaluate`'s claims: per claim its verdict, what it rests on and
    each check's statement."""
    out = []
    for claim in checked:
        suffix = " (only some of its checks could be computed in this budget)" if claim["partly"] else ""
        said = {AGREES: "the runs agree", DISAGREES: "the runs disagree"}.get(
            claim["verdict"], claim["verdict"]
        )
        rests = f" ({claim['basis']})" if claim["basis"] else ""
        out.append(f"- **{claim['claim']}**: {said}{suffix}{rests}.")
        for o in claim["checks"]:
            mark = {True: "holds", False: "fails", None: "not computed"}[o["held"]]
            out.append(f"  - {mark}: {o['text']}.")
    return out
