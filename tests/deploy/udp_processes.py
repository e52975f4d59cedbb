"""Helpers of the transport tests: deployment processes the test owns, a stub runtime, a recording driver."""

from __future__ import annotations

import contextlib
import os
import select
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


class Part:
    """One ``python -m marlax.deploy.<part> --config FLEET`` process, ready once it printed its first line."""

    def __init__(self, part: str, config: Path, ready_s: float = 20.0):
        env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}
        self.part = part
        self.proc = subprocess.Popen(
            [sys.executable, "-m", f"marlax.deploy.{part}", "--config", str(config)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
            cwd=ROOT,
        )
        ready, _, _ = select.select([self.proc.stdout], [], [], ready_s)
        line = self.proc.stdout.readline() if ready else ""
        if not line.startswith(f"{part}:"):
            self.end()
            raise RuntimeError(f"{part} did not start: {line!r} {self.proc.stderr.read()!r}")
        self.banner = line.strip()

    def end(self, sig: int = signal.SIGTERM, timeout_s: float = 5.0) -> int:
        """End the process (``sig`` first, then SIGKILL) and reap it; its exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout_s)
        for stream in (self.proc.stdout, self.proc.stderr):
            with contextlib.suppress(Exception):
                stream.close()
        return self.proc.returncode


class Parts:
    """The processes a test starts; :meth:`end_all` ends every one (call it in ``finally``)."""

    def __init__(self):
        self.parts: list[Part] = []

    def start(self, part: str, config: Path) -> Part:
        self.parts.append(Part(part, config))
        return self.parts[-1]

    def end_all(self) -> None:
        for part in self.parts:
            part.end()


class GreedyStub:
    """A numpy runtime with the deployment interface: each robot takes the move nearest its target.

    ``observe`` gives ``[2, 4]``: the robot's position and its target; ``act`` the greedy move.
    """

    num_agents, obs_dim = 2, 4

    def __init__(self, targets, step_px: float = 10.0, success_radius: float = 5.0):
        self.moves = step_px * np.array([[0, 1], [0, -1], [-1, 0], [1, 0]], np.float32)  # [A, 2]
        self.action_dim = len(self.moves)
        self.targets = np.asarray(targets, np.float32)  # [2, 2]
        self.success_radius, self.collision_radius = float(success_radius), 10.0

    def observe(self, positions: np.ndarray) -> np.ndarray:
        return np.concatenate([positions, self.targets], axis=-1).astype(np.float32)

    def act(self, obs: np.ndarray) -> np.ndarray:
        after = obs[..., :, None, :2] + self.moves  # [N, A, 2]
        return np.argmin(np.linalg.norm(after - obs[..., :, None, 2:], axis=-1), axis=-1)


class RecordingDriver:
    """Wraps a driver (or none) and records each call with its ``time.monotonic()``."""

    def __init__(self, inner=None):
        self.inner, self.calls, self.lock = inner, [], threading.Lock()

    def move(self, heading_xy, step_px):
        with self.lock:
            self.calls.append(("move", time.monotonic(), tuple(heading_xy), step_px))
        if self.inner is not None:
            self.inner.move(heading_xy, step_px)

    def stop(self):
        with self.lock:
            self.calls.append(("stop", time.monotonic(), None, 0.0))
        if self.inner is not None:
            self.inner.stop()

    def close(self):
        if self.inner is not None:
            self.inner.close()

    def count(self, kind: str) -> int:
        with self.lock:
            return sum(1 for call in self.calls if call[0] == kind)

    def first_after(self, kind: str, after: float):
        with self.lock:
            return next((c for c in self.calls if c[0] == kind and c[1] >= after), None)


def wait_until(predicate, timeout_s: float, step_s: float = 0.01) -> bool:
    """Poll ``predicate`` until true or ``timeout_s`` passes."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(step_s)
    return bool(predicate())


def read_log(path: Path) -> list[dict]:
    import json

    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
