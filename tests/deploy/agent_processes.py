"""Helpers of the agent tests: a private Prosody, fleet files, and agent processes the test owns."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import yaml

from marlax.deploy import fleet as fleet_file
from marlax.deploy import xmpp

ROOT = Path(__file__).resolve().parents[2]
STUB = ROOT / "tests" / "deploy" / "stub_robot.py"
STRANGER = ROOT / "tests" / "deploy" / "stranger.py"
FAST = {"reply_by_s": 2.0, "task_timeout_s": 6.0, "retries": 1, "stay_s": 0.1}


def make_fleet(folder: Path, xmpp_port: int | None = None, **broker) -> Path:
    """A loopback demo fleet in ``folder`` with broker settings ``FAST`` updated by ``broker``."""
    return fleet_file.write_demo_fleet(folder, xmpp_port=xmpp_port, broker={**FAST, **broker})


def edit_fleet(path: Path, out: Path, **sections) -> Path:
    """A copy of fleet file ``path`` at ``out`` (same folder) with sections updated from ``sections``."""
    raw = yaml.safe_load(path.read_text())
    for name, values in sections.items():
        raw[name] = {**(raw.get(name) or {}), **values} if isinstance(values, dict) else values
    out.write_text(yaml.safe_dump(raw, sort_keys=False))
    fleet_file.load(out)
    return out


def server_for(path: Path, extra_accounts: dict[str, str] | None = None) -> xmpp.ProsodyServer:
    """A private Prosody with the fleet's accounts (and ``extra_accounts``), started."""
    server = xmpp.ProsodyServer.for_fleet(fleet_file.load(path))
    server.accounts.update(extra_accounts or {})
    return server.start()


def read_jsonl(path: Path) -> list[dict]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.startswith("{")]


class Procs:
    """Processes a test starts, each with its output in a file; :meth:`end_all` ends every one."""

    def __init__(self, folder: Path):
        self.folder, self.procs = folder, {}
        self.env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}

    def start(self, name: str, argv: list[str]) -> subprocess.Popen:
        out = open(self.folder / f"{name}.out", "w")  # noqa: SIM115 (the child holds it)
        proc = subprocess.Popen(
            [sys.executable, *argv], stdout=out, stderr=subprocess.STDOUT, env=self.env, cwd=ROOT
        )
        out.close()
        self.procs[name] = proc
        return proc

    def output(self, name: str) -> str:
        return (self.folder / f"{name}.out").read_text()

    def events(self, name: str) -> list[dict]:
        return read_jsonl(self.folder / f"{name}.out")

    def robot(self, config: Path, name: str, duration: float = 0.2, ready_s: float = 30.0, **extra: str):
        argv = [str(STUB), "--config", str(config), "--name", name, "--duration", str(duration)]
        argv += ["--calls", str(self.folder / f"{name}.calls")]
        for key, value in extra.items():
            argv += [f"--{key}", value]
        proc = self.start(name, argv)
        self.wait_for(name, "robot_agent:", ready_s)
        return proc

    def broker(self, config: Path, *args: str, name: str = "broker") -> subprocess.Popen:
        return self.start(name, ["-m", "marlax.deploy.broker", "--config", str(config), *args])

    def calls(self, robot: str) -> list[dict]:
        return read_jsonl(self.folder / f"{robot}.calls")

    def wait_for(self, name: str, text: str, timeout_s: float) -> None:
        """Wait until process ``name`` printed ``text``; fail with its output otherwise."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if text in self.output(name):
                return
            if self.procs[name].poll() is not None:
                break
            time.sleep(0.05)
        raise AssertionError(f"{name} did not print {text!r} in {timeout_s:g} s:\n{self.output(name)}")

    def wait_exit(self, name: str, timeout_s: float) -> int:
        try:
            return self.procs[name].wait(timeout_s)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"{name} still runs after {timeout_s:g} s:\n{self.output(name)}") from None

    def kill(self, name: str) -> None:
        self.procs[name].send_signal(signal.SIGKILL)
        self.procs[name].wait(10)

    def end_all(self, timeout_s: float = 8.0) -> None:
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.terminate()
        for proc in self.procs.values():
            try:
                proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout_s)


def outcomes(log_path: Path) -> dict[str, list[dict]]:
    """Each task id of the task log with its outcome records (a complete log has exactly one each)."""
    records = read_jsonl(log_path)
    result: dict[str, list[dict]] = {r["task_id"]: [] for r in records if r["kind"] == "task"}
    for record in records:
        if record["kind"] == "outcome":
            result.setdefault(record["task_id"], []).append(record)
    return result
