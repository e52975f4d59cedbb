"""A robot's agent: takes tasks from the broker over FIPA-ACL and runs them on the robot loop.

On a ``request`` from the configured broker (messages from any other address
are refused and logged, never acted on) it replies:

- ``refuse`` when the model is unknown, it is busy with another task, or the
  request arrives after its reply-by;
- otherwise ``agree``, then runs :meth:`RobotLoop.execute` for the model in a
  worker thread (the SPADE event loop stays free) for at most the request's
  ``time_limit_s`` less a margin, so the robot's own verdict reaches the
  broker before the broker's deadline; then ``inform`` with the outcome
  (``result``: moves, holds, elapsed time, last position, distance to the
  target) or ``failure`` with the reason (``timeout``, ``stopped``).

A request in a conversation it already has is answered from what it knows
(``agree`` while running; ``agree`` and the stored outcome once finished),
never run twice: that is what makes the broker's retries and restarts safe.
After the XMPP server drops it and it reconnects, it sends again the outcomes
it reached while offline. Events (refusals, tasks, reconnects) are printed to
stdout as JSON lines.

This module runs on the robots: it imports neither JAX nor anything that does.
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import json
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from typing import Any, Protocol

from marlax.deploy import fipa, xmpp
from marlax.deploy.fleet import Fleet, read_secret

REMEMBERED = 256  # conversations whose outcome is kept to answer repeated requests


class Loop(Protocol):
    """What the agent drives: :class:`marlax.deploy.robot_loop.RobotLoop`."""

    def execute(self, model: str, deadline_s: float, should_stop: Callable[[], bool]) -> Any: ...


def emit(event: str, **fields: Any) -> None:
    """One event as a JSON line on stdout."""
    print(
        json.dumps({"event": event, "t": round(time.time(), 6), **fields}, sort_keys=True, default=str),
        flush=True,
    )


def result_of(outcome: Any) -> dict[str, Any]:
    """The JSON-ready result of an outcome; the per-step decision times are summarised, not listed."""
    fields = dataclasses.asdict(outcome) if dataclasses.is_dataclass(outcome) else dict(outcome)
    times = sorted(fields.pop("decision_s", None) or [])
    if times:
        fields["decision_ms_median"] = round(1000.0 * times[len(times) // 2], 3)
        fields["decision_ms_p99"] = round(1000.0 * times[min(len(times) - 1, int(0.99 * len(times)))], 3)
    return json.loads(json.dumps(fields, default=str))


def time_limit(limit_s: float) -> float:
    """How long the robot drives for a task allowed ``limit_s``: a margin less, for the reply's way back."""
    return limit_s - min(1.0, 0.1 * limit_s)


class RobotAgent(fipa.FipaAgent):
    """Robot ``name`` of ``fleet`` on ``loop`` (see the module docstring)."""

    def __init__(self, fleet: Fleet, name: str, loop: Loop, address: xmpp.XmppAddress):
        robot = fleet.robot(name)
        password = read_secret(robot.password, fleet.base_dir).decode()
        super().__init__(robot.jid, password, address, [fleet.broker.jid])
        self.fleet, self.robot_name, self.robot_loop = fleet, name, loop
        self.broker = fipa.bare(fleet.broker.jid)
        self.running: str | None = None  # the conversation being executed
        self.should_stop = threading.Event()
        self.finished: OrderedDict[str, tuple[fipa.Acl, float]] = OrderedDict()  # conversation -> outcome
        self.work: asyncio.Task | None = None

    async def on_refused(self, msg: Any, sender: str, reason: str) -> None:
        emit("refused", robot=self.robot_name, sender=sender, reason=reason)
        if reason == "stranger":
            # Say no, so a misconfigured sender learns why; nothing it sent is acted on.
            reply = fipa.Acl(fipa.NOT_UNDERSTOOD, msg.thread or "none", {"reason": "sender not authorised"})
            await self.send_acl(sender, reply)

    async def on_message(self, acl: fipa.Acl) -> None:
        if acl.performative != fipa.REQUEST:
            emit(
                "ignored",
                robot=self.robot_name,
                performative=acl.performative,
                conversation=acl.conversation_id,
            )
            return
        task_id, model = acl.content["task_id"], acl.content["model"]
        if acl.conversation_id in self.finished:
            outcome, _ = self.finished[acl.conversation_id]
            emit("repeat", robot=self.robot_name, task_id=task_id, answered="outcome")
            await self.send_acl(self.broker, acl.reply(fipa.AGREE, {"task_id": task_id}))
            await self.send_acl(self.broker, outcome)
            return
        if acl.conversation_id == self.running:
            emit("repeat", robot=self.robot_name, task_id=task_id, answered="agree")
            await self.send_acl(self.broker, acl.reply(fipa.AGREE, {"task_id": task_id}))
            return
        reason = None
        if acl.reply_by is not None and time.time() > acl.reply_by:
            reason = "request arrived after its reply-by"
        elif model not in self.fleet.models:
            reason = f"unknown model {model!r}; models: {', '.join(sorted(self.fleet.models))}"
        elif self.running is not None:
            reason = "busy with another task"
        if reason is not None:
            emit("refuse", robot=self.robot_name, task_id=task_id, reason=reason)
            await self.send_acl(self.broker, acl.reply(fipa.REFUSE, {"task_id": task_id, "reason": reason}))
            return
        self.running = acl.conversation_id
        emit("agree", robot=self.robot_name, task_id=task_id, model=model)
        await self.send_acl(self.broker, acl.reply(fipa.AGREE, {"task_id": task_id}))
        self.work = asyncio.ensure_future(self._execute(acl))

    async def _execute(self, request: fipa.Acl) -> None:
        task_id, model = request.content["task_id"], request.content["model"]
        limit = time_limit(float(request.content["time_limit_s"]))
        try:
            outcome = await asyncio.get_running_loop().run_in_executor(
                None, self.robot_loop.execute, model, limit, self.should_stop.is_set
            )
            result = result_of(outcome)
            if result.get("status") == "done":
                reply = request.reply(fipa.INFORM, {"task_id": task_id, "result": result})
            else:
                reason = str(result.get("reason") or result.get("status"))
                reply = request.reply(fipa.FAILURE, {"task_id": task_id, "reason": reason, "result": result})
        except Exception as error:  # a fault of the loop or the driver is the task's failure, reported
            reply = request.reply(fipa.FAILURE, {"task_id": task_id, "reason": f"robot error: {error!r}"})
        self.finished[request.conversation_id] = (reply, time.time())
        while len(self.finished) > REMEMBERED:
            self.finished.popitem(last=False)
        self.running = None
        emit(reply.performative, robot=self.robot_name, task_id=task_id, reason=reply.content.get("reason"))
        await self.send_acl(self.broker, reply)

    async def on_reconnected(self) -> None:
        emit("reconnected", robot=self.robot_name)
        since = (self.disconnected_at or time.time()) - 1.0
        for reply, when in list(self.finished.values()):
            if when >= since:  # may not have reached the broker; it ignores what it already has
                await self.send_acl(self.broker, reply)

    async def finish(self, timeout_s: float = 5.0) -> None:
        """Stop the task under way (reported as a failure ``stopped``), then leave the server."""
        self.should_stop.set()
        if self.work is not None and not self.work.done():
            try:
                await asyncio.wait_for(asyncio.shield(self.work), timeout_s)
            except asyncio.TimeoutError:
                emit("stop_timeout", robot=self.robot_name)
            await asyncio.sleep(0.2)  # let the failure leave before the stream closes
        await self.shutdown()


def make_loop(fleet: Fleet, name: str) -> tuple[Any, Callable[[], None]]:
    """The real robot loop of robot ``name`` (its models, its driver) and a function that closes both."""
    from marlax.deploy import driver, runtime
    from marlax.deploy.robot_loop import RobotLoop

    runtimes = {model: runtime.load(fleet.model(model)) for model in fleet.models}
    motors = driver.make(fleet, name)
    loop = RobotLoop(fleet, name, runtimes, motors)

    def close() -> None:
        loop.close()
        motors.close()

    return loop, close


async def run_async(fleet: Fleet, name: str, loop: Loop, stop: asyncio.Event) -> None:
    """Serve the broker's tasks on ``loop`` until ``stop`` is set."""
    address = xmpp.XmppAddress(fleet.xmpp.host, fleet.xmpp.port, fleet.xmpp.domain, fleet.xmpp.ca_file)
    agent = RobotAgent(fleet, name, loop, address)
    try:
        await agent.connect()
        print(f"robot_agent: {agent.jid} on {address.host}:{address.port}", flush=True)
        await stop.wait()
    finally:
        await agent.finish()


def run(fleet: Fleet, name: str, loop: Loop | None = None, stop_event: threading.Event | None = None) -> None:
    """Run robot ``name``'s agent until SIGTERM/SIGINT (or ``stop_event``); ``loop`` ``None`` builds
    the real one (:func:`make_loop`)."""
    fleet.robot(name)
    close: Callable[[], None] = lambda: None
    if loop is None:
        loop, close = make_loop(fleet, name)

    async def main() -> None:
        await run_async(fleet, name, loop, fipa.stop_signal(stop_event))

    try:
        asyncio.run(main())
    finally:
        close()
        # What the robot dropped and why, and the holds it made, for whoever reads its output.
        dropped, holds = getattr(loop, "dropped", None), getattr(loop, "holds", None)
        decisions = list(getattr(loop, "decision_times", ()))
        emit(
            "stopped",
            robot=name,
            dropped=dict(dropped or {}),
            holds=dict(holds or {}),
            backlog_discarded=getattr(loop, "backlog_discarded", 0),
            decision_ms=[round(1000.0 * t, 4) for t in decisions],
        )


def main(argv: list[str] | None = None, loop: Loop | None = None) -> int:
    """``python -m marlax.deploy.robot_agent --config FLEET.yaml --name ROBOT [--xmpp HOST:PORT]``."""
    parser = argparse.ArgumentParser(prog="python -m marlax.deploy.robot_agent", description=run.__doc__)
    parser.add_argument("--name", required=True, help="which robot of the fleet file")
    return fipa.agent_main(parser, argv, lambda fleet, args: run(fleet, args.name, loop=loop))


if __name__ == "__main__":
    raise SystemExit(main())
