"""The Ray executor: every run is a Ray task with its share of CPUs.

``address=None`` starts a local Ray instance (``num_cpus`` CPUs, default all of
this machine's); ``"auto"`` or ``"HOST:PORT"`` joins a running cluster. Each task
asks for ``cpus_per_run`` CPUs and runs in a worker whose ``XLA_FLAGS`` are this
process's with ``devices_per_run`` host devices (default: its CPUs), so a run
trains as the same program, on as many devices, as the local executor would
train it with that many devices: with equal device counts the metrics are equal.
Workers share this process's compilation cache folder. Tasks write their run
directories themselves, so on a multi-node cluster the study directory must be
on a filesystem every node sees, and every node needs marlax installed.

Ray is an optional extra (``pip install "marlax[ray]"``); without it this
executor is a one-line error naming the extra.
"""

from __future__ import annotations

import logging
import os
import pathlib
from collections.abc import Callable, Sequence
from typing import Any

from marlax.errors import MarlaxError
from marlax.experiment.studydir import StudyDir
from marlax.hostflags import DEVICES_FLAG, usable_cores
from marlax.studies.execute import FAILED, FINISHED, Outcome, one_line
from marlax.studies.plan import Job, Planned
from marlax.studies.progress import StudyProgress

EXTRA_HINT = 'the Ray executor needs Ray: pip install "marlax[ray]"'


def import_ray() -> Any:
    """The ``ray`` module, or a :class:`MarlaxError` naming the extra that installs it."""
    try:
        import ray
    except ImportError:
        raise MarlaxError(EXTRA_HINT) from None
    return ray


def worker_flags(devices: int, flags: str | None = None) -> str:
    """``flags`` (default: this process's ``XLA_FLAGS``) with ``devices`` host devices."""
    current = os.environ.get("XLA_FLAGS", "") if flags is None else flags
    kept = [f for f in current.split() if DEVICES_FLAG not in f]
    return " ".join([*kept, f"--{DEVICES_FLAG}={devices}"])


def train_task(job: dict[str, Any], path: str) -> dict[str, Any]:
    """What a Ray task runs: the job in its run directory; returns the outcome as a dict."""
    from marlax import hostflags
    from marlax.studies.execute import run_job

    hostflags.use_compile_cache()  # MARLAX_COMPILE_CACHE comes with the task's environment
    return run_job(Job.from_dict(job), pathlib.Path(path)).to_dict()


class RayExecutor:
    """Run the study's runs as Ray tasks, as many at once as the cluster's CPUs allow."""

    name = "ray"

    def __init__(
        self,
        address: str | None = None,
        cpus_per_run: int | None = None,
        devices_per_run: int | None = None,
        num_cpus: int | None = None,
    ):
        import_ray()
        self.address = address
        self.cpus_per_run = cpus_per_run or usable_cores()
        self.devices_per_run = devices_per_run or self.cpus_per_run
        self.num_cpus = num_cpus
        if self.cpus_per_run < 1 or self.devices_per_run < 1:
            raise MarlaxError("--cpus-per-run must be >= 1")

    def _connect(self, ray: Any) -> bool:
        """Start or join Ray; True when this call started it (and must shut it down)."""
        if ray.is_initialized():
            return False
        options: dict[str, Any] = {"log_to_driver": False, "logging_level": logging.ERROR}
        try:
            if self.address:
                ray.init(address=self.address, **options)
            else:
                cpus = max(self.num_cpus or usable_cores(), self.cpus_per_run)
                ray.init(num_cpus=cpus, include_dashboard=False, **options)
        except (ConnectionError, RuntimeError, ValueError) as err:
            where = f"at {self.address!r}" if self.address else "locally"
            raise MarlaxError(f"cannot start or join a Ray cluster {where}: {one_line(err)}") from None
        return True

    def _environment(self) -> dict[str, str]:
        import jax

        cache = jax.config.jax_compilation_cache_dir
        return {
            "XLA_FLAGS": worker_flags(self.devices_per_run),
            "MARLAX_COMPILE_CACHE": str(pathlib.Path(cache).resolve()) if cache else "off",
        }

    def execute(
        self,
        todo: Sequence[Planned],
        study: StudyDir,
        progress: StudyProgress,
        done: Callable[[Outcome], None],
    ) -> None:
        """Submit every planned run, then report each outcome as its task ends."""
        ray = import_ray()
        started = self._connect(ray)
        remote = ray.remote(train_task).options(
            num_cpus=self.cpus_per_run,
            max_retries=0,
            runtime_env={"env_vars": self._environment()},
        )
        pending: dict[Any, Planned] = {}
        try:
            for planned in todo:
                path = str(study.run(planned.job.label).path.resolve())
                pending[remote.remote(planned.job.to_dict(), path)] = planned
            progress.status(f"{len(pending)} runs on Ray, {self.cpus_per_run} CPUs each")
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    planned = pending.pop(ref)
                    try:
                        outcome = Outcome.from_dict(ray.get(ref))
                    except Exception as err:  # the task or its worker died
                        outcome = Outcome(planned.job.label, FAILED, f"Ray task failed: {one_line(err)}")
                    progress.end_run(planned.env_steps, trained=outcome.state == FINISHED)
                    progress.status(f"{len(pending)} runs left on Ray")
                    done(outcome)
        except KeyboardInterrupt:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
        finally:
            if started:
                ray.shutdown()
