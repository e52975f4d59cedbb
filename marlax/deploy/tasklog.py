"""The broker's task log: append-only JSON lines, flushed and fsynced one line at a time.

Every line is one JSON object with ``v`` (the format version, 1), ``t`` (Unix
time, seconds) and ``kind``:

- ``run``: the first line; ``run_id``, which makes conversation ids unique
  across runs of the same plan.
- ``task``: a task is known: ``task_id``, ``robot``, ``model``, ``episode``.
- ``message``: a FIPA message sent (``dir`` ``out``) or received (``in``):
  ``task_id``, ``performative``, ``conversation_id``, and for a request
  ``attempt`` and ``reply_by``; for a received reply ``rtt_ms`` (request sent
  to reply received) and the ``content``.
- ``timeout``: no reply in time: ``task_id``, ``attempt``, ``waiting_for``
  (``agree`` or ``outcome``).
- ``refused``: a message not acted on: ``sender``, ``reason``.
- ``outcome``: how a task ended, exactly once per task: ``task_id``,
  ``status`` ``done`` or ``failed``, ``reason`` (``None`` when done), ``result``.

:meth:`TaskLog.states` reads the log back into each task's state; a task
without an ``outcome`` is open. A crash in the middle of a write leaves at most
one partial last line: opening the log drops it (it was never acknowledged to
anyone), so the next line starts clean.

This module runs on the robots' side of the deployment: it imports neither JAX nor anything that does.
"""

from __future__ import annotations

import json
import os
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from marlax.errors import MarlaxError

VERSION = 1
DONE, FAILED, OPEN = "done", "failed", "open"


@dataclass(frozen=True)
class TaskState:
    """One task as the log tells it: ``status`` ``open``, ``done`` or ``failed``; ``requests`` sent,
    ``agree_timeouts`` (requests that got no agree or refuse in time), whether it was ``agreed``,
    and the ``outcome`` record once it ended."""

    task_id: str
    robot: str
    model: str
    episode: int
    status: str = OPEN
    requests: int = 0
    agree_timeouts: int = 0
    agreed: bool = False
    outcome: dict[str, Any] | None = None


def read_records(path: Path | str) -> list[dict[str, Any]]:
    """Every complete line of the log at ``path`` (a partial last line is left out)."""
    path = Path(path)
    if not path.exists():
        return []
    records = []
    data = path.read_bytes()
    lines = data.split(b"\n")
    for number, line in enumerate(lines[:-1], start=1):  # the piece after the last newline is partial
        try:
            record = json.loads(line)
        except ValueError:
            raise MarlaxError(f"task log {path}: line {number} is not JSON; the log is damaged") from None
        if not isinstance(record, dict) or record.get("v") != VERSION or "kind" not in record:
            raise MarlaxError(f"task log {path}: line {number} is not a version {VERSION} record")
        records.append(record)
    return records


def states(records: list[dict[str, Any]]) -> dict[str, TaskState]:
    """Each task's state from the log's records, in the order the tasks first appear."""
    tasks: dict[str, dict[str, Any]] = {}
    for record in records:
        kind, task_id = record["kind"], record.get("task_id")
        if kind == "task":
            tasks.setdefault(
                task_id,
                {
                    "task_id": task_id,
                    "robot": record["robot"],
                    "model": record["model"],
                    "episode": record["episode"],
                },
            )
        elif task_id in tasks:
            task = tasks[task_id]
            if kind == "message" and record["dir"] == "out" and record["performative"] == "request":
                task["requests"] = task.get("requests", 0) + 1
            elif kind == "message" and record["dir"] == "in" and record["performative"] == "agree":
                task["agreed"] = True
            elif kind == "timeout" and record["waiting_for"] == "agree":
                task["agree_timeouts"] = task.get("agree_timeouts", 0) + 1
            elif kind == "outcome" and task.get("outcome") is None:
                task["outcome"], task["status"] = record, record["status"]
    return {task_id: TaskState(**fields) for task_id, fields in tasks.items()}


class TaskLog:
    """The append-only log at ``path``; opening it reads what is there (see the module docstring)."""

    def __init__(self, path: Path | str):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._drop_partial_line()
        self.records = read_records(self.path)
        new = not self.path.exists()
        self._file = open(self.path, "a", encoding="utf-8")  # noqa: SIM115 (held open; closed by close)
        if new:
            _fsync_dir(self.path.parent)
        runs = [r for r in self.records if r["kind"] == "run"]
        self.run_id = runs[0]["run_id"] if runs else uuid.uuid4().hex[:12]
        if not runs:
            self.append({"kind": "run", "run_id": self.run_id})

    def _drop_partial_line(self) -> None:
        if not self.path.exists():
            return
        data = self.path.read_bytes()
        end = data.rfind(b"\n") + 1
        if end != len(data):
            with open(self.path, "r+b") as handle:
                handle.truncate(end)
                handle.flush()
                os.fsync(handle.fileno())

    def append(self, record: dict[str, Any]) -> dict[str, Any]:
        """Write ``record`` (with ``v`` and ``t`` added) as one line, flushed and fsynced."""
        record = {"v": VERSION, "t": round(time.time(), 6), **record}
        line = json.dumps(record, sort_keys=True, separators=(",", ":"), allow_nan=False)
        self._file.write(line + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())
        self.records.append(record)
        return record

    def states(self) -> dict[str, TaskState]:
        """Each task's state (see :func:`states`)."""
        return states(self.records)

    def add_task(self, task_id: str, robot: str, model: str, episode: int) -> None:
        """Record a task unless the log knows it already."""
        if task_id not in self.states():
            self.append(
                {"kind": "task", "task_id": task_id, "robot": robot, "model": model, "episode": episode}
            )

    def end(self, task_id: str, status: str, reason: str | None = None, result: Any = None) -> bool:
        """Record the outcome of ``task_id`` unless it has one; ``True`` when this call recorded it."""
        if status not in (DONE, FAILED):
            raise MarlaxError(f"task log: an outcome is {DONE} or {FAILED}, got {status!r}")
        state = self.states().get(task_id)
        if state is None:
            raise MarlaxError(f"task log: no task {task_id!r}")
        if state.status != OPEN:
            return False
        self.append(
            {"kind": "outcome", "task_id": task_id, "status": status, "reason": reason, "result": result}
        )
        return True

    def close(self) -> None:
        self._file.close()


def _fsync_dir(folder: Path) -> None:
    """Make a new file's directory entry durable too."""
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
