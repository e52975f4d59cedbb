"""The broker: hands tasks to the robot agents over the FIPA request protocol and logs every step.

A task is ``(robot, model, episode)``; its id is ``e{episode:04d}-{model}-{robot}``
and its conversation id ``{run_id}:{task_id}`` (the run id comes from the task
log), the same for every attempt, so a robot that already has the task
recognises a repeated request and does not run it twice.

For each task the broker sends ``request`` (content: ``task_id``, ``model``,
``episode``, ``time_limit_s``) with a reply-by ``reply_by_s`` ahead, waits for
``agree`` or ``refuse`` until then and, on a timeout, asks again up to
``retries`` more times before recording failure. After ``agree`` it waits for
``inform`` (done) or ``failure`` until ``task_timeout_s`` after the agree and
records failure at that deadline. ``refuse`` ends the task as failed.

Tasks are run in phases: every task of one episode and model at once (both
robots outbound), then ``stay_s`` at the goals, then the next phase (both
return), then the next episode. The plan comes from a YAML file of tasks or
from ``--episodes N``.

Everything goes to the task log (:mod:`marlax.deploy.tasklog`) before it is
acted on. A restarted broker reads it: finished tasks are not run again, open
ones are asked for again in the same conversation; tasks the log knows that
the new plan lacks are finished too, so none is lost. When every task has an
outcome the broker prints one JSON line with the counts and exits.

This module runs on the robots' side of the deployment: it imports neither JAX nor anything that does.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import threading
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from marlax.deploy import fipa, xmpp
from marlax.deploy.fleet import Fleet, read_secret
from marlax.deploy.tasklog import DONE, FAILED, OPEN, TaskLog
from marlax.errors import MarlaxError

MODEL_ORDER = ("outbound", "return")  # within an episode: to the goals first, then back

log = logging.getLogger("marlax.deploy.broker")


@dataclass(frozen=True)
class Task:
    """Robot ``robot`` drives model ``model`` in episode ``episode``."""

    robot: str
    model: str
    episode: int

    @property
    def task_id(self) -> str:
        return f"e{self.episode:04d}-{self.model}-{self.robot}"


def plan(robots: list[str], episodes: int, models: tuple[str, ...] = MODEL_ORDER) -> list[Task]:
    """``episodes`` episodes: every robot outbound, then every robot back."""
    return [Task(robot, model, e) for e in range(episodes) for model in models for robot in robots]


def load_tasks(path: Path | str, fleet: Fleet) -> list[Task]:
    """Tasks from a YAML file ``tasks: [{robot: NAME, model: NAME, episode: INT}, ...]``."""
    path = Path(path)
    try:
        raw = yaml.safe_load(path.read_text())
    except OSError as error:
        raise MarlaxError(f"tasks file {path}: cannot read: {error.strerror}") from None
    except yaml.YAMLError:
        raise MarlaxError(f"tasks file {path}: not valid YAML") from None
    if not isinstance(raw, dict) or set(raw) != {"tasks"} or not isinstance(raw["tasks"], list):
        raise MarlaxError(f"tasks file {path}: must be a mapping with one key, tasks: a list of tasks")
    tasks = []
    for i, item in enumerate(raw["tasks"]):
        where = f"tasks file {path}: tasks[{i}]"
        if not isinstance(item, dict) or set(item) != {"robot", "model", "episode"}:
            raise MarlaxError(f"{where}: must have exactly the keys robot, model, episode")
        episode = item["episode"]
        if isinstance(episode, bool) or not isinstance(episode, int) or episode < 0:
            raise MarlaxError(f"{where}.episode: must be an integer >= 0, got {episode!r}")
        fleet.robot(str(item["robot"]))
        fleet.model(str(item["model"]))
        tasks.append(Task(str(item["robot"]), str(item["model"]), episode))
    ids = [t.task_id for t in tasks]
    for i, task_id in enumerate(ids):
        if task_id in ids[:i]:
            raise MarlaxError(f"tasks file {path}: tasks[{i}] repeats task {task_id}")
    return tasks


def phases(tasks: list[Task]) -> list[list[Task]]:
    """Tasks grouped by (episode, model), episodes in order and ``outbound`` before ``return``."""
    order = {m: i for i, m in enumerate(MODEL_ORDER)}
    seen: dict[str, int] = {}
    for task in tasks:
        seen.setdefault(task.model, len(order) + len(seen))
    groups: dict[tuple[int, int], list[Task]] = {}
    for task in tasks:
        groups.setdefault((task.episode, order.get(task.model, seen[task.model])), []).append(task)
    return [groups[key] for key in sorted(groups)]


class BrokerAgent(fipa.FipaAgent):
    """The broker's SPADE agent: routes each reply to the conversation waiting for it."""

    def __init__(self, fleet: Fleet, address: xmpp.XmppAddress, tasklog: TaskLog):
        password = read_secret(fleet.broker.password, fleet.base_dir).decode()
        super().__init__(fleet.broker.jid, password, address, [r.jid for r in fleet.robots])
        self.fleet, self.tasklog = fleet, tasklog
        self.waiting: dict[str, tuple[str, asyncio.Queue]] = {}  # conversation id -> (robot JID, replies)

    async def on_message(self, acl: fipa.Acl) -> None:
        entry = self.waiting.get(acl.conversation_id)
        if entry is None or entry[0] != acl.sender:
            # A late or repeated reply of a task that has ended, or another robot's: logged, not acted on.
            self.tasklog.append(
                {
                    "kind": "refused",
                    "sender": acl.sender,
                    "reason": "no open conversation",
                    "conversation_id": acl.conversation_id,
                    "performative": acl.performative,
                }
            )
            return
        entry[1].put_nowait((acl, time.monotonic()))

    async def on_refused(self, msg: Any, sender: str, reason: str) -> None:
        await super().on_refused(msg, sender, reason)
        self.tasklog.append({"kind": "refused", "sender": sender, "reason": reason})


class Broker:
    """Runs a plan of tasks through ``agent`` (see the module docstring)."""

    def __init__(self, fleet: Fleet, agent: BrokerAgent, tasklog: TaskLog):
        self.fleet, self.agent, self.tasklog = fleet, agent, tasklog
        self.config = fleet.broker

    async def run_task(self, task_id: str) -> None:
        """Drive one task to its outcome (nothing when the log says it has ended)."""
        state = self.tasklog.states()[task_id]
        if state.status != OPEN:
            return
        robot = self.fleet.robot(state.robot)
        conversation = f"{self.tasklog.run_id}:{task_id}"
        replies: asyncio.Queue = asyncio.Queue()
        self.agent.waiting[conversation] = (fipa.bare(robot.jid), replies)
        try:
            await self._drive(task_id, state, robot.jid, conversation, replies)
        finally:
            del self.agent.waiting[conversation]

    async def _drive(
        self, task_id: str, state: Any, jid: str, conversation: str, replies: asyncio.Queue
    ) -> None:
        c = self.config
        attempts = max(1, c.retries + 1 - state.agree_timeouts)
        content = {
            "task_id": task_id,
            "model": state.model,
            "episode": state.episode,
            "time_limit_s": c.task_timeout_s,
        }
        deadline = None  # of the outcome, once agreed (monotonic seconds)
        for attempt in range(1, attempts + 1):
            acl = fipa.Acl(fipa.REQUEST, conversation, content, reply_by=time.time() + c.reply_by_s)
            self.tasklog.append(
                {
                    "kind": "message",
                    "dir": "out",
                    "performative": fipa.REQUEST,
                    "task_id": task_id,
                    "conversation_id": conversation,
                    "attempt": state.requests + attempt,
                    "reply_by": acl.reply_by,
                }
            )
            sent = time.monotonic()  # after the log's fsync: the round trip is the network's and the robot's
            await self.agent.send_acl(jid, acl)
            answer = await self._next(replies, sent + c.reply_by_s, task_id, sent)
            if answer is None:
                self.tasklog.append(
                    {
                        "kind": "timeout",
                        "task_id": task_id,
                        "attempt": state.requests + attempt,
                        "waiting_for": "agree",
                    }
                )
                continue
            reply, received = answer
            if reply.performative == fipa.AGREE:
                deadline = received + c.task_timeout_s
                break
            self._finish(task_id, reply)
            return
        if deadline is None:
            self.tasklog.end(task_id, FAILED, f"no agree or refuse after {attempts} request(s)")
            return
        while True:
            answer = await self._next(replies, deadline, task_id, None)
            if answer is None:
                self.tasklog.append({"kind": "timeout", "task_id": task_id, "waiting_for": "outcome"})
                self.tasklog.end(
                    task_id, FAILED, f"no inform or failure within {c.task_timeout_s:g} s of agree"
                )
                return
            if answer[0].performative != fipa.AGREE:  # a repeated agree changes nothing
                self._finish(task_id, answer[0])
                return

    async def _next(
        self, replies: asyncio.Queue, deadline: float, task_id: str, sent: float | None
    ) -> tuple[fipa.Acl, float] | None:
        """The next reply before ``deadline`` (monotonic), logged; ``None`` at the deadline."""
        wait = deadline - time.monotonic()
        if wait <= 0:
            return None
        try:
            reply, received = await asyncio.wait_for(replies.get(), wait)
        except asyncio.TimeoutError:
            return None
        record: dict[str, Any] = {
            "kind": "message",
            "dir": "in",
            "performative": reply.performative,
            "task_id": task_id,
            "conversation_id": reply.conversation_id,
            "content": dict(reply.content),
        }
        if sent is not None:
            record["rtt_ms"] = round((received - sent) * 1000.0, 3)
        self.tasklog.append(record)
        return reply, received

    def _finish(self, task_id: str, reply: fipa.Acl) -> None:
        if reply.performative == fipa.INFORM:
            self.tasklog.end(task_id, DONE, None, reply.content.get("result"))
        elif reply.performative == fipa.REFUSE:
            self.tasklog.end(task_id, FAILED, f"refused: {reply.content.get('reason')}")
        elif reply.performative == fipa.FAILURE:
            self.tasklog.end(task_id, FAILED, str(reply.content.get("reason")))
        else:
            self.tasklog.end(task_id, FAILED, f"unexpected {reply.performative}: {dict(reply.content)}")

    async def run(self, tasks: list[Task], stop: asyncio.Event) -> None:
        """Every task of the plan (and every open task of the log) to its outcome, phase by phase."""
        for task in tasks:
            self.tasklog.add_task(task.task_id, task.robot, task.model, task.episode)
        known = self.tasklog.states()
        everything = [Task(s.robot, s.model, s.episode) for s in known.values()]
        groups = phases(everything)
        for i, group in enumerate(groups):
            if stop.is_set():
                return
            open_ids = [t.task_id for t in group if self.tasklog.states()[t.task_id].status == OPEN]
            if not open_ids:
                continue
            await _until(stop, asyncio.gather(*(self.run_task(task_id) for task_id in open_ids)))
            last_of_episode = i + 1 == len(groups) or groups[i + 1][0].episode != group[0].episode
            if not last_of_episode and self.config.stay_s > 0:
                await _until(stop, asyncio.sleep(self.config.stay_s))  # the robots stay at the goal


async def _until(stop: asyncio.Event, work: Any) -> None:
    """Await ``work`` unless ``stop`` is set first (then cancel it: open tasks stay open in the log)."""
    job = asyncio.ensure_future(work)
    stopper = asyncio.ensure_future(stop.wait())
    await asyncio.wait({job, stopper}, return_when=asyncio.FIRST_COMPLETED)
    stopper.cancel()
    if not job.done():
        job.cancel()
        await asyncio.gather(job, return_exceptions=True)
    else:
        job.result()


def summary(tasklog: TaskLog) -> dict[str, Any]:
    """Counts of the log's tasks by status, refusals by reason, and the request -> agree times (ms)."""
    statuses = Counter(s.status for s in tasklog.states().values())
    refused = Counter(r["reason"].split(":")[0] for r in tasklog.records if r["kind"] == "refused")
    ordered = sorted(
        r["rtt_ms"]
        for r in tasklog.records
        if r["kind"] == "message" and r["performative"] == "agree" and "rtt_ms" in r
    )
    return {
        "tasks": sum(statuses.values()),
        "done": statuses[DONE],
        "failed": statuses[FAILED],
        "open": statuses[OPEN],
        "refused": dict(refused),
        "agree_ms_median": ordered[len(ordered) // 2] if ordered else None,
        "agree_ms_max": ordered[-1] if ordered else None,
    }


async def run_async(
    fleet: Fleet, tasks: list[Task], stop: asyncio.Event | None = None, task_log: Path | None = None
) -> dict[str, Any]:
    """Connect, run ``tasks`` (resuming the log), disconnect; the :func:`summary`."""
    stop = stop or asyncio.Event()
    tasklog = TaskLog(task_log or fleet.broker.task_log)
    address = xmpp.XmppAddress(fleet.xmpp.host, fleet.xmpp.port, fleet.xmpp.domain, fleet.xmpp.ca_file)
    agent = BrokerAgent(fleet, address, tasklog)
    try:
        await agent.connect()
        print(f"broker: {agent.jid} on {address.host}:{address.port}, log {tasklog.path}", flush=True)
        await Broker(fleet, agent, tasklog).run(tasks, stop)
        return summary(tasklog)
    finally:
        await agent.shutdown()
        tasklog.close()


def run(
    fleet: Fleet,
    tasks_file: str | Path | None = None,
    episodes: int | None = None,
    stop_event: threading.Event | None = None,
) -> dict[str, Any]:
    """Run the broker until every task has an outcome (or SIGTERM/SIGINT); print and return the summary.

    The plan is ``tasks_file`` if given, else ``episodes`` episodes (default 1) of every robot.
    """
    if tasks_file is not None and episodes is not None:
        raise MarlaxError("broker: give a tasks file or a number of episodes, not both")
    if tasks_file is not None:
        tasks = load_tasks(tasks_file, fleet)
    else:
        tasks = plan([r.name for r in fleet.robots], episodes or 1)
        for task in tasks:
            fleet.model(task.model)

    async def main() -> dict[str, Any]:
        return await run_async(fleet, tasks, fipa.stop_signal(stop_event))

    result = asyncio.run(main())
    print(json.dumps(result, sort_keys=True), flush=True)
    return result


def main(argv: list[str] | None = None) -> int:
    """``python -m marlax.deploy.broker --config FLEET.yaml [--tasks FILE | --episodes N]
    [--xmpp HOST:PORT]``."""
    parser = argparse.ArgumentParser(prog="python -m marlax.deploy.broker", description=run.__doc__)
    parser.add_argument("--tasks", type=Path, help="a YAML file of tasks")
    parser.add_argument("--episodes", type=int, help="episodes of outbound, stay, return for every robot")

    def start(fleet: Fleet, args: argparse.Namespace) -> None:
        if args.episodes is not None and args.episodes < 1:
            raise MarlaxError(f"--episodes: must be >= 1, got {args.episodes}")
        run(fleet, tasks_file=args.tasks, episodes=args.episodes)

    return fipa.agent_main(parser, argv, start)


if __name__ == "__main__":
    raise SystemExit(main())
