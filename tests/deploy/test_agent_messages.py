"""FIPA messages on SPADE messages, and the task log read back after a crash."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest
from spade.message import Message

from marlax.deploy import fipa
from marlax.deploy.tasklog import TaskLog, read_records
from marlax.errors import MarlaxError

REQUEST = {"task_id": "e0000-outbound-robot0", "model": "outbound", "episode": 0, "time_limit_s": 5.0}


def test_encode_decode_round_trip():
    acl = fipa.Acl(fipa.REQUEST, "run:e0000", REQUEST, reply_by=1_800_000_000.25)
    msg = fipa.encode(acl, "robot0@localhost", sender="broker@localhost")
    msg.sender = "Broker@localhost/res"  # as the server delivers it: a full JID
    back = fipa.decode(msg)
    assert (
        back.performative == "request" and back.conversation_id == "run:e0000" and msg.thread == "run:e0000"
    )
    assert dict(back.content) == REQUEST and back.reply_by == pytest.approx(1_800_000_000.25)
    assert back.sender == "broker@localhost" and back.reply_with == acl.reply_with
    reply = back.reply(fipa.AGREE, {"task_id": REQUEST["task_id"]})
    assert reply.in_reply_to == acl.reply_with and reply.conversation_id == "run:e0000"


@pytest.mark.parametrize(
    "change, reason",
    [
        (lambda m: m.set_metadata("ontology", "other"), "ontology"),
        (lambda m: m.set_metadata("performative", "propose"), "performative"),
        (lambda m: setattr(m, "body", "{not json"), "not JSON"),
        (lambda m: setattr(m, "body", json.dumps({**REQUEST, "episode": "0"})), "episode"),
        (lambda m: setattr(m, "body", json.dumps({**REQUEST, "time_limit_s": -1})), "time_limit_s"),
        (lambda m: m.set_metadata("reply-by", "tomorrow"), "reply-by"),
        (lambda m: setattr(m, "body", "x" * 70000), "longer"),
    ],
)
def test_bad_messages_are_refused_with_a_reason(change, reason):
    msg = fipa.encode(fipa.Acl(fipa.REQUEST, "c", REQUEST, reply_by=time.time()), "r@localhost")
    change(msg)
    with pytest.raises(fipa.BadMessage, match=reason):
        fipa.decode(msg)
    with pytest.raises(fipa.BadMessage, match="protocol"):
        fipa.decode(Message(to="r@localhost", body="{}"))


def test_task_log_survives_a_torn_last_line_and_ends_a_task_once(tmp_path):
    path = tmp_path / "tasks.jsonl"
    log = TaskLog(path)
    log.add_task("t1", "robot0", "outbound", 0)
    log.add_task("t2", "robot1", "outbound", 0)
    assert log.end("t1", "done", None, {"moves": 3}) and not log.end("t1", "failed", "late")
    run_id = log.run_id
    log.close()
    with open(path, "a") as handle:
        handle.write('{"v":1,"kind":"outcome","task_id":"t2","sta')  # a crash in the middle of a write
    again = TaskLog(path)
    assert again.run_id == run_id
    states = again.states()
    assert states["t1"].status == "done" and states["t2"].status == "open"
    again.add_task("t1", "robot0", "outbound", 0)  # known: not added twice
    assert again.end("t2", "failed", "deadline")
    again.close()
    records = read_records(path)
    assert [r["kind"] for r in records].count("task") == 2
    assert [r["task_id"] for r in records if r["kind"] == "outcome"] == ["t1", "t2"]
    with pytest.raises(MarlaxError, match="no task"):
        TaskLog(path).end("t3", "done")


def test_agent_modules_import_without_jax():
    blocker = "import sys; sys.modules['jax'] = None; sys.modules['flax'] = None\n"
    code = blocker + "import marlax.deploy.broker, marlax.deploy.robot_agent, marlax.deploy.xmpp\nprint('ok')"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr
