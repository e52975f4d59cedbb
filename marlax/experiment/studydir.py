"""The study directory: what a study leaves on disk, written atomically.

Layout::

    OUT/study.json      the study as run: name, budget, seeds, tasks, jobs, report spec,
                        what the quick budget reduces, machine and commit at the start
    OUT/status.json     per run label: finished or failed (with its one-line reason) and
                        the wall seconds of its last attempt
    OUT/runs/LABEL/     one ordinary run directory per run (config.yaml, metrics.csv, ...)
    OUT/report.md       the report, with OUT/figures/*.png beside it

Whether a run is finished is read from its own ``summary.json``; ``status.json``
only adds what a run directory cannot hold (why a run failed, as a run whose
configuration is bad never gets a directory).
"""

from __future__ import annotations

import json
import os
import pathlib
from collections.abc import Mapping
from typing import Any

from marlax.errors import MarlaxError
from marlax.experiment.rundir import SUMMARY, RunDir, atomic_write

STUDY = "study.json"
STATUS = "status.json"
REPORT = "report.md"
RUNS = "runs"
FIGURES = "figures"


class StudyDir:
    """A study directory at ``path``."""

    def __init__(self, path: str | os.PathLike):
        self.path = pathlib.Path(path)

    @property
    def runs(self) -> pathlib.Path:
        return self.path / RUNS

    @property
    def figures(self) -> pathlib.Path:
        return self.path / FIGURES

    @property
    def report(self) -> pathlib.Path:
        return self.path / REPORT

    def run(self, label: str) -> RunDir:
        return RunDir(self.runs / label)

    def is_study(self) -> bool:
        return (self.path / STUDY).is_file()

    def _read(self, name: str) -> dict[str, Any]:
        path = self.path / name
        if not path.exists():
            return {}
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError):
            raise MarlaxError(f"{path} is not readable JSON") from None
        if not isinstance(data, dict):
            raise MarlaxError(f"{path} is not a study record")
        return data

    def _write(self, name: str, data: Mapping[str, Any]) -> None:
        try:
            atomic_write(self.path / name, json.dumps(dict(data), indent=2, sort_keys=False) + "\n")
        except OSError as err:
            reason = err.strerror or err
            raise MarlaxError(f"cannot write the study directory {str(self.path)!r} ({reason})") from None

    def study(self) -> dict[str, Any]:
        """The study record (``{}`` if there is none)."""
        return self._read(STUDY)

    def write_study(self, record: Mapping[str, Any]) -> None:
        self._write(STUDY, record)

    def status(self) -> dict[str, dict[str, Any]]:
        """``{label: {"state": finished | failed, "reason": ..., "seconds": ...}}``."""
        return self._read(STATUS)

    def record(self, label: str, state: str, **fields: Any) -> None:
        """Set run ``label``'s status (replacing what was recorded for it before)."""
        status = self.status()
        status[label] = {"state": state, **{k: v for k, v in fields.items() if v is not None}}
        self._write(STATUS, status)

    def finished(self, label: str) -> bool:
        """Whether run ``label`` finished (its ``summary.json`` says so)."""
        return bool(self.run(label).read_json(SUMMARY).get("finished"))
