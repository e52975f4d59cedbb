"""Running a study: plan it, record it, train what is left, write the report.

:func:`open_study` plans the jobs and creates (or reopens) the study directory;
reopening one checks that it holds the same jobs, so a second call on the same
directory goes on where the first stopped: finished runs are skipped, interrupted
ones resume exactly from their last checkpoint (the runner's resume), and runs
that failed are tried again (a deterministic failure fails the same way).
:func:`run` then hands the remaining jobs to an executor (local or Ray), records
each outcome in ``status.json`` as it arrives and writes the report at the end.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from typing import Any, Protocol

from marlax.errors import MarlaxError
from marlax.experiment.studydir import StudyDir
from marlax.studies import estimate
from marlax.studies.execute import FAILED, FINISHED, Outcome
from marlax.studies.plan import Planned, budget_changes, plan, total_steps
from marlax.studies.progress import StudyProgress, duration
from marlax.studies.spec import Study


class Executor(Protocol):
    """Trains planned runs and reports each :class:`Outcome` through ``done``."""

    name: str

    def execute(
        self,
        todo: Sequence[Planned],
        study: StudyDir,
        progress: StudyProgress,
        done: Callable[[Outcome], None],
    ) -> None: ...


@dataclasses.dataclass
class Opened:
    """A planned study and its directory."""

    spec: Study
    budget: str
    directory: StudyDir
    planned: list[Planned]

    def todo(self) -> list[Planned]:
        """Runs still to train: well configured and not finished."""
        return [p for p in self.planned if p.config is not None and not self.directory.finished(p.job.label)]

    def estimate(self) -> tuple[float | None, str]:
        """Seconds the remaining runs need on this machine, and the basis of that figure."""
        return estimate.study_seconds(self.directory, self.todo(), self.spec.reference, self.planned)

    def summary_line(self) -> str:
        """``N runs x S seeds, X environment steps; estimated T on this machine (basis)``."""
        todo = self.todo()
        seeds = sorted({p.job.seeds for p in self.planned})
        finished = sum(self.directory.finished(p.job.label) for p in self.planned)
        bad = sum(p.config is None for p in self.planned)
        text = (
            f"{self.spec.name} ({self.budget} budget): {len(self.planned)} runs x "
            f"{'/'.join(map(str, seeds))} seeds, {total_steps(self.planned):,} environment steps"
        )
        if finished or bad:
            text += f" ({finished} finished, {bad} badly configured, {len(todo)} to train)"
        seconds, basis = self.estimate()
        if todo:
            text += f"; estimated {duration(seconds)} on this machine" if seconds is not None else ""
            text += f" ({basis})" if seconds is not None else "; no time estimate (no reference costs)"
        return text


def _record(opened: Opened, executor: str) -> dict[str, Any]:
    from marlax.analysis import machine

    spec = opened.spec
    return {
        "name": spec.name,
        "description": spec.description,
        "budget": opened.budget,
        "budget_changes": budget_changes(spec, opened.budget) if opened.budget != "full" else [],
        "budget_description": spec.budget(opened.budget).description,
        "quick_minutes": spec.quick_minutes,
        "tasks": {name: task.title for name, task in spec.tasks.items()},
        "methods": spec.methods(),
        "jobs": [p.job.to_dict() for p in opened.planned],
        "evaluation": dataclasses.asdict(spec.evaluation.merged(spec.budget(opened.budget).evaluation)),
        "report": spec.report.record(),
        "executor": executor,
        "created": time.strftime("%Y-%m-%d %H:%M:%S"),
        "commit": machine.commit(),
        "machine": machine.describe(),
    }


def open_study(
    spec: Study, out: str, budget: str, seeds: int | None = None, executor: str = "local"
) -> Opened:
    """Plan ``spec`` under ``budget`` and create or reopen its directory ``out``."""
    directory = StudyDir(out)
    opened = Opened(spec, budget, directory, plan(spec, budget, seeds))
    record = _record(opened, executor)
    existing = directory.study()
    if existing:
        if existing.get("jobs") != record["jobs"]:
            raise MarlaxError(
                f"{str(directory.path)!r} holds another study or other settings ({existing.get('name')}, "
                f"{existing.get('budget')} budget); choose another --out"
            )
        if existing.get("report") != record["report"]:
            # The report options do not change what trains: a study file's edited report section
            # applies to the next report of a study directory that trained the same jobs.
            directory.write_study({**existing, "report": record["report"]})
        return opened
    if directory.path.exists() and any(directory.path.iterdir()):
        raise MarlaxError(
            f"{str(directory.path)!r} exists and is not a study directory; choose another --out"
        )
    directory.write_study(record)
    return opened


@dataclasses.dataclass(frozen=True)
class Result:
    """What a study run ended with."""

    finished: list[str]
    failed: dict[str, str]
    report: Any


def run(
    opened: Opened,
    executor: Executor,
    *,
    progress: bool = True,
    log: Callable[[str], None] = print,
    report: bool = True,
) -> Result:
    """Train the runs of ``opened`` that are left, record their outcomes, write the report."""
    directory = opened.directory
    for p in opened.planned:
        if p.config is None:
            directory.record(p.job.label, FAILED, reason=p.error)
            log(f"{p.job.label}: failed: {p.error}")
    todo = opened.todo()
    seconds, _ = opened.estimate()
    bar = StudyProgress(
        progress,
        opened.spec.name,
        runs=len(opened.planned),
        runs_done=len(opened.planned) - len(todo),
        total_steps=total_steps(opened.planned),
        steps_done=total_steps(opened.planned) - sum(p.env_steps for p in todo),
        estimate_seconds=seconds,
        log=log,
    )
    steps = {p.job.label: p.env_steps - estimate.trained_steps(directory, p) for p in todo}

    def done(outcome: Outcome) -> None:
        if outcome.state == FINISHED:
            directory.record(
                outcome.label, FINISHED, seconds=round(outcome.seconds, 3), steps=steps[outcome.label]
            )
            value = outcome.summary.get("eval_return_mean")
            shown = f"; evaluation return {value:.3f}" if isinstance(value, (int, float)) else ""
            bar.log(f"{outcome.label}: finished in {duration(outcome.seconds)}{shown}")
        else:
            directory.record(outcome.label, FAILED, reason=outcome.reason, seconds=round(outcome.seconds, 3))
            bar.log(f"{outcome.label}: failed: {outcome.reason}")

    try:
        executor.execute(todo, directory, bar, done)
    finally:
        bar.close()
    status = directory.status()
    finished = [p.job.label for p in opened.planned if directory.finished(p.job.label)]
    failed = {
        p.job.label: str(status.get(p.job.label, {}).get("reason", "not finished"))
        for p in opened.planned
        if p.job.label not in finished
    }
    path = None
    if report:
        from marlax.analysis.report import write

        path = write(directory.path)
    return Result(finished, failed, path)
