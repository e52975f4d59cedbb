"""One progress bar for a whole study: runs done, the current run's steps/s, time left.

The bar counts environment steps of all runs (all seeds). Time left is the steps
still to train divided by the rate this session has achieved so far (compilation
and evaluation included, so it is not optimistic); before the first steps are
trained it is the study's estimate.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any


def duration(seconds: float) -> str:
    """``45 s``, ``12 min``, ``3 h 05 min``."""
    if seconds != seconds or seconds < 0:  # NaN
        return "unknown"
    if seconds < 90:
        return f"{seconds:.0f} s"
    minutes = seconds / 60
    if minutes < 90:
        return f"{minutes:.0f} min"
    hours, rest = divmod(round(minutes), 60)
    return f"{hours} h {rest:02d} min"


class StudyProgress:
    """The study's bar (or, when disabled, nothing but the log lines)."""

    def __init__(
        self,
        enabled: bool,
        title: str,
        runs: int,
        runs_done: int,
        total_steps: int,
        steps_done: int,
        estimate_seconds: float | None = None,
        log: Callable[[str], None] = print,
    ):
        self._log = log
        self.runs, self.runs_done = runs, runs_done
        self.total, self.done = max(total_steps, 1), steps_done
        self.estimate = estimate_seconds
        self.start = time.perf_counter()
        self.session_steps = 0
        self.run_base = 0  # steps of the current run before this session's chunks
        self.run_steps = 0
        self.speed = "waiting"
        self.bar: Any = None
        if enabled:
            from rich.progress import BarColumn, Progress, TextColumn

            self.bar = Progress(
                TextColumn("[bold]{task.description}"),
                BarColumn(bar_width=24),
                TextColumn("runs {task.fields[runs]}"),
                TextColumn("time left {task.fields[left]}"),
                TextColumn("{task.fields[speed]}"),
            )
            self.task = self.bar.add_task(title, total=self.total, completed=self.done, **self._fields())
            self.bar.start()

    def _left(self) -> str:
        remaining = max(self.total - self.done, 0)
        elapsed = time.perf_counter() - self.start
        if self.session_steps > 0 and elapsed > 0:
            return duration(remaining / (self.session_steps / elapsed))
        return duration(self.estimate) if self.estimate is not None else "unknown"

    def _fields(self) -> dict[str, str]:
        return {"runs": f"{self.runs_done}/{self.runs}", "speed": self.speed, "left": self._left()}

    def _refresh(self) -> None:
        if self.bar is not None:
            self.bar.update(self.task, completed=self.done, **self._fields())

    def start_run(self, label: str, steps_before: int = 0) -> None:
        """Run ``label`` starts (``steps_before``: its steps already trained, all seeds)."""
        self.run_base = steps_before
        self.run_steps = steps_before
        self.speed = f"{label if len(label) <= 32 else label[:31] + '…'}: compiling"
        self._refresh()

    def chunk(self, info: dict[str, Any], seeds: int) -> None:
        """The runner's per-chunk report (``env_steps`` per seed, ``steps_per_second``)."""
        steps = int(info.get("env_steps", 0)) * seeds
        new = max(steps - self.run_steps, 0)
        self.run_steps = steps
        self.done += new
        self.session_steps += new
        label = self.speed.split(":", 1)[0]
        self.speed = f"{label}: {float(info.get('steps_per_second', 0.0)):,.0f} steps/s"
        self._refresh()

    def status(self, text: str) -> None:
        """Show ``text`` where the current run's speed goes (e.g. runs queued on a cluster)."""
        self.speed = text
        self._refresh()

    def end_run(self, steps: int, trained: bool = True) -> None:
        """The current run ended; ``steps`` is its whole size (all seeds), counted as done; they
        count towards the session's rate only if ``trained`` (not for a run that failed)."""
        new = max(steps - self.run_steps, 0)
        self.done += new
        if trained:
            self.session_steps += new
        self.runs_done += 1
        self.run_steps = 0
        self._refresh()

    def log(self, text: str) -> None:
        """Print a line above the bar (without a bar: pass it to the ``log`` function)."""
        if self.bar is not None:
            self.bar.console.print(text, markup=False, highlight=False)
        else:
            self._log(text)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()
            self.bar = None
