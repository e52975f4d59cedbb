"""The local executor: runs one after another in this process.

Each run's seeds train as one program over this machine's devices, exactly as
``marlax train`` trains them; programs compiled for an earlier run, here or in an
earlier process, load from the persistent compilation cache (turned on by the
command line) when a later run has the same shapes and settings.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from marlax.experiment.studydir import StudyDir
from marlax.studies.estimate import trained_steps
from marlax.studies.execute import FINISHED, Outcome, run_job
from marlax.studies.plan import Planned
from marlax.studies.progress import StudyProgress


class LocalExecutor:
    """Train the runs in order in this process."""

    name = "local"

    def execute(
        self,
        todo: Sequence[Planned],
        study: StudyDir,
        progress: StudyProgress,
        done: Callable[[Outcome], None],
    ) -> None:
        """Train every planned run; ``done`` is called with each outcome as soon as it is known."""
        for planned in todo:
            job = planned.job
            progress.start_run(job.label, trained_steps(study, planned))
            outcome = run_job(
                job,
                study.run(job.label).path,
                on_chunk=lambda info, seeds=job.seeds: progress.chunk(info, seeds),
                log=progress.log,
            )
            progress.end_run(planned.env_steps, trained=outcome.state == FINISHED)
            done(outcome)
