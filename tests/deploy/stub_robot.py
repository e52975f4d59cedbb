"""A robot agent process on a stand-in loop, for the agent tests (no arena, tracker or policy).

``python tests/deploy/stub_robot.py --config FLEET --name robot0 --duration 0.3 --calls FILE
[--outcome done|timeout]``: the real :mod:`marlax.deploy.robot_agent` over the real XMPP server;
only :meth:`execute` is stood in for. Every call of it is appended to ``--calls`` as a JSON line,
so a test can tell whether a task ran, and how often.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from marlax.deploy import robot_agent  # noqa: E402
from marlax.deploy.robot_loop import Outcome  # noqa: E402


class StubLoop:
    """Takes ``duration_s`` per task (or until told to stop or the deadline), then ``outcome``."""

    def __init__(self, duration_s: float, outcome: str, calls: Path):
        self.duration_s, self.outcome, self.calls = duration_s, outcome, calls

    def execute(self, model, deadline_s, should_stop):
        start = time.monotonic()
        with open(self.calls, "a") as handle:
            handle.write(json.dumps({"model": model, "deadline_s": deadline_s, "t": time.time()}) + "\n")
        status, reason = "done", None
        while time.monotonic() - start < self.duration_s:
            if should_stop():
                status, reason = "failure", "stopped"
                break
            if time.monotonic() - start >= deadline_s:
                status, reason = "failure", "timeout"
                break
            time.sleep(0.01)
        if status == "done" and self.outcome != "done":
            status, reason = "failure", self.outcome
        elapsed = time.monotonic() - start
        return Outcome(status, reason, 7, {"stale": 0}, elapsed, (200.0, 300.0), 1.5, [0.001, 0.002])


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--duration", type=float, default=0.2)
    parser.add_argument("--outcome", default="done")
    parser.add_argument("--calls", type=Path, required=True)
    args, rest = parser.parse_known_args()
    raise SystemExit(robot_agent.main(rest, loop=StubLoop(args.duration, args.outcome, args.calls)))
