"""Train one job in its run directory and report how it ended; shared by every executor.

A run that fails, because its configuration is bad (:class:`MarlaxError`), its
losses became NaN (:class:`~marlax.experiment.runner.TrainingDiverged`) or anything
else went wrong in it, becomes a failed :class:`Outcome` with a one-line reason,
so the rest of the study goes on. An interruption (Ctrl-C) is not a failure: it
propagates, and the run resumes from its last checkpoint next time.
"""

from __future__ import annotations

import dataclasses
import inspect
import pathlib
import time
from collections.abc import Callable
from typing import Any

from marlax.studies.plan import Job, resolve

FINISHED = "finished"
FAILED = "failed"


@dataclasses.dataclass(frozen=True)
class Outcome:
    """How a job ended: finished (with the run's summary) or failed (with a one-line reason)."""

    label: str
    state: str
    reason: str | None = None
    seconds: float = 0.0
    summary: dict[str, Any] = dataclasses.field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Outcome:
        return cls(**data)


def one_line(err: BaseException) -> str:
    """The first line of an error's message, prefixed by its type unless it is a marlax error."""
    from marlax.errors import MarlaxError
    from marlax.experiment.runner import TrainingDiverged

    text = (str(err).strip().splitlines() or [""])[0]
    if isinstance(err, (MarlaxError, TrainingDiverged)):
        return text or type(err).__name__
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


def accepts(fn: Callable, name: str) -> bool:
    """Whether ``fn`` takes a keyword argument ``name``."""
    try:
        params = inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False
    return name in params or any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())


def run_job(
    job: Job,
    path: pathlib.Path,
    *,
    on_chunk: Callable[[dict], None] | None = None,
    log: Callable[[str], None] = lambda _: None,
) -> Outcome:
    """Train (or resume) ``job`` in the run directory ``path``; never raises for a failed run."""
    from marlax.experiment import runner
    from marlax.experiment.rundir import RunDir

    start = time.perf_counter()
    try:
        config = resolve(job)
        kwargs: dict[str, Any] = {"progress": False, "log": log}
        if on_chunk is not None and accepts(runner.train, "on_chunk"):
            kwargs["on_chunk"] = on_chunk
        summary = runner.train(config, RunDir(path), job.preset, **kwargs)
    except Exception as err:  # every failure of one run is recorded; the study goes on
        return Outcome(job.label, FAILED, one_line(err), time.perf_counter() - start)
    seconds = time.perf_counter() - start
    if not summary.get("finished"):
        return Outcome(job.label, FAILED, "training stopped before the end", seconds, dict(summary))
    return Outcome(job.label, FINISHED, None, seconds, dict(summary))
