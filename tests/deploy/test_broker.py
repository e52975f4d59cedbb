"""The broker and robot agents as separate processes over a real Prosody on loopback.

The robots run the real agent (:mod:`marlax.deploy.robot_agent`) on a stand-in loop
(``stub_robot.py``) that takes a fixed time per task; everything between them is real: FIPA
messages through the XMPP server, the task log on disk, processes killed and restarted.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest
import yaml

from tests.deploy.agent_processes import (
    STRANGER,
    Procs,
    edit_fleet,
    make_fleet,
    outcomes,
    read_jsonl,
    server_for,
)


@pytest.fixture
def rig(tmp_path, prosody_installed):
    """A fleet file, its private Prosody (accounts created, plus ``stranger``), and the processes."""
    config = make_fleet(tmp_path / "fleet")
    server = server_for(config, {"stranger": "stranger-password"})
    procs = Procs(tmp_path)
    try:
        yield config, server, procs
    finally:
        procs.end_all()
        server.close()


def tasks_file(folder, *tasks):
    path = folder / "tasks.yaml"
    path.write_text(yaml.safe_dump({"tasks": [dict(robot=r, model=m, episode=e) for r, m, e in tasks]}))
    return path


def test_request_agree_inform_round_trip(rig):
    config, _, procs = rig
    procs.robot(config, "robot0")
    procs.robot(config, "robot1")
    procs.broker(config, "--episodes", "1")
    assert procs.wait_exit("broker", 40) == 0, procs.output("broker")
    ended = outcomes(config.parent / "tasks.jsonl")
    assert sorted(ended) == sorted(f"e0000-{m}-robot{i}" for m in ("outbound", "return") for i in (0, 1))
    for task_id, records in ended.items():
        assert len(records) == 1 and records[0]["status"] == "done", (task_id, records)
        assert records[0]["result"]["moves"] == 7  # the stand-in loop's outcome, carried in the inform
    records = read_jsonl(config.parent / "tasks.jsonl")
    agrees = [r for r in records if r["kind"] == "message" and r["performative"] == "agree"]
    assert len(agrees) == 4 and all(r["rtt_ms"] > 0 for r in agrees)
    # Both robots went out before either came back (the phases), and the stay lies between.
    first_return = min(
        r["t"] for r in records if r.get("performative") == "request" and "return" in r["task_id"]
    )
    last_outbound = max(r["t"] for r in records if r["kind"] == "outcome" and "outbound" in r["task_id"])
    assert first_return - last_outbound >= 0.1
    assert [c["model"] for c in procs.calls("robot0")] == ["outbound", "return"]


def test_robot_refuses_an_unknown_model(rig, tmp_path):
    config, _, procs = rig
    # The broker's copy of the fleet knows a model the robot's does not.
    broker_config = edit_fleet(
        config,
        config.parent / "broker.yaml",
        models={"outbound": "exports/outbound", "return": "exports/return", "dance": "exports/dance"},
    )
    procs.robot(config, "robot0")
    procs.broker(broker_config, "--tasks", str(tasks_file(tmp_path, ("robot0", "dance", 0))))
    assert procs.wait_exit("broker", 30) == 0, procs.output("broker")
    (record,) = outcomes(config.parent / "tasks.jsonl")["e0000-dance-robot0"]
    assert record["status"] == "failed" and record["reason"].startswith("refused: unknown model 'dance'")
    assert procs.calls("robot0") == []  # nothing ran


def test_message_from_a_stranger_is_refused_and_logged(rig):
    config, server, procs = rig
    procs.robot(config, "robot0")
    procs.start(
        "stranger",
        [
            str(STRANGER),
            server.host,
            str(server.port),
            "stranger@localhost",
            "stranger-password",
            "robot0@localhost",
        ],
    )
    procs.wait_for("stranger", "stranger: ready", 30)
    assert procs.wait_exit("stranger", 30) == 0, procs.output("stranger")
    replies = procs.events("stranger")
    assert replies == [{"performative": "not-understood", "content": {"reason": "sender not authorised"}}]
    refused = [e for e in procs.events("robot0") if e["event"] == "refused"]
    assert refused and refused[0]["sender"] == "stranger@localhost" and refused[0]["reason"] == "stranger"
    assert not any(e["event"] in ("agree", "inform") for e in procs.events("robot0"))
    assert procs.calls("robot0") == []


def test_no_reply_by_the_deadline_is_retried_then_failed(rig, tmp_path):
    config, _, procs = rig
    config = edit_fleet(config, config, broker={"reply_by_s": 0.6, "retries": 2})
    # No robot agent runs: every request goes unanswered.
    procs.broker(config, "--tasks", str(tasks_file(tmp_path, ("robot0", "outbound", 0))))
    assert procs.wait_exit("broker", 30) == 0, procs.output("broker")
    records = [
        r for r in read_jsonl(config.parent / "tasks.jsonl") if r.get("task_id") == "e0000-outbound-robot0"
    ]
    requests = [r for r in records if r.get("performative") == "request"]
    timeouts = [r for r in records if r["kind"] == "timeout"]
    assert [r["attempt"] for r in requests] == [1, 2, 3] and len(timeouts) == 3
    for request, timeout in zip(requests, timeouts, strict=True):
        assert 0.6 <= timeout["t"] - request["t"] < 1.5  # each waited its reply-by, no longer
    (outcome,) = [r for r in records if r["kind"] == "outcome"]
    assert outcome["status"] == "failed" and outcome["reason"] == "no agree or refuse after 3 request(s)"


def wait_for_agrees(log: Path, task: str, count: int, timeout_s: float) -> None:
    """Wait until the broker's task log holds ``count`` agrees of tasks whose id contains ``task``
    (or ``timeout_s`` passes: the test's own assertions then say what is missing)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        agreed = [r for r in read_jsonl(log) if r.get("performative") == "agree" and task in r["task_id"]]
        if len(agreed) >= count:
            return
        time.sleep(0.02)


def test_robot_killed_mid_task_fails_at_the_deadline(rig, tmp_path):
    config, _, procs = rig
    config = edit_fleet(config, config, broker={"task_timeout_s": 3.0})
    procs.robot(config, "robot0", duration=60.0)
    procs.broker(config, "--tasks", str(tasks_file(tmp_path, ("robot0", "outbound", 0))))
    # Kill the robot once the broker has logged its agree (the robot's own log of sending it can come
    # first, and a kill then would lose the message in flight, leaving a task that was never agreed).
    log = config.parent / "tasks.jsonl"
    wait_for_agrees(log, "e0000-outbound", 1, 30)
    procs.kill("robot0")
    assert procs.wait_exit("broker", 30) == 0, procs.output("broker")
    records = read_jsonl(log)
    agree = next(r for r in records if r.get("performative") == "agree")
    (outcome,) = outcomes(config.parent / "tasks.jsonl")["e0000-outbound-robot0"]
    assert outcome["status"] == "failed" and outcome["reason"] == "no inform or failure within 3 s of agree"
    assert 3.0 <= outcome["t"] - agree["t"] < 4.0


def test_broker_killed_and_restarted_ends_every_task_once(rig):
    config, _, procs = rig
    procs.robot(config, "robot0", duration=0.8)
    procs.robot(config, "robot1", duration=0.8)
    log = config.parent / "tasks.jsonl"
    procs.broker(config, "--episodes", "2")
    # Kill the broker while tasks are under way: after the second phase's agrees, before its outcomes.
    wait_for_agrees(log, "e0000-return", 2, 40)
    procs.kill("broker")
    open_now = [t for t, ends in outcomes(log).items() if not ends]
    assert any("e0000-return" in t for t in open_now), open_now  # killed with tasks open
    procs.broker(config, "--episodes", "2", name="broker2")
    assert procs.wait_exit("broker2", 60) == 0, procs.output("broker2")
    ended = outcomes(log)
    assert len(ended) == 8
    assert all(len(records) == 1 for records in ended.values()), ended
    assert all(records[0]["status"] == "done" for records in ended.values()), ended
    for robot in ("robot0", "robot1"):  # and no task ran twice
        runs = [c["model"] for c in procs.calls(robot)]
        assert runs == ["outbound", "return", "outbound", "return"], (robot, runs)


def test_xmpp_server_restart_loses_no_task(rig):
    config, server, procs = rig
    config = edit_fleet(config, config, broker={"task_timeout_s": 12.0, "reply_by_s": 3.0, "retries": 3})
    procs.robot(config, "robot0", duration=2.0)
    procs.robot(config, "robot1", duration=2.0)
    procs.broker(config, "--episodes", "1")
    procs.wait_for("robot0", '"event": "agree"', 30)
    procs.wait_for("robot1", '"event": "agree"', 30)
    server.restart(down_s=1.0)  # mid-task: both robots are driving
    assert procs.wait_exit("broker", 90) == 0, procs.output("broker")
    ended = outcomes(config.parent / "tasks.jsonl")
    assert len(ended) == 4 and all(len(records) == 1 for records in ended.values()), ended
    assert all(records[0]["status"] == "done" for records in ended.values()), ended
    for robot in ("robot0", "robot1"):
        assert any(e["event"] == "reconnected" for e in procs.events(robot)), procs.output(robot)
        assert len(procs.calls(robot)) == 2
