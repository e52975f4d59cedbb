"""The FIPA request protocol on SPADE messages, and the agent base both sides share.

A message is an :class:`Acl`: its performative, conversation id, ``reply-with``
/ ``in-reply-to`` message ids, an optional reply-by deadline and a JSON object
as content. On the wire it is a SPADE :class:`~spade.message.Message`: the
content is the body, everything else is metadata under the FIPA-ACL names
SPADE's own builder uses (``performative``, ``conversation-id``, ``reply-with``,
``in-reply-to``, ``reply-by`` as ISO 8601 UTC with milliseconds, ``protocol``
``fipa-request``, ``language`` ``json``, ``ontology`` :data:`ONTOLOGY`), and the
conversation id is also the XMPP thread. :func:`decode` parses, then checks
every field and the content keys each performative needs; what fails raises
:class:`BadMessage` with a short reason and is never half-applied.

:class:`FipaAgent` is a SPADE agent that connects to an :class:`XmppAddress`
(verifying the server's certificate against ``ca_file`` when one is set,
otherwise not: demo and tests only), reconnects on its own after the server
drops it, and hands each message to :meth:`FipaAgent.on_message` only when the
sender's bare JID is one it trusts (the server stamps the sender of every
stanza from the authenticated session, so a client cannot forge it). Anything
else goes to :meth:`FipaAgent.on_refused` and is never acted on.

This module runs on the robots: it imports neither JAX nor anything that does.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import datetime as dt
import json
import logging
import math
import signal
import ssl
import sys
import threading
import time
import uuid
from collections import Counter
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from spade.agent import Agent
from spade.behaviour import CyclicBehaviour
from spade.message import Message

from marlax.deploy.xmpp import XmppAddress
from marlax.errors import MarlaxError

PROTOCOL = "fipa-request"
LANGUAGE = "json"
ONTOLOGY = "marlax-robot-task-v1"  # the content schema below; a change of it is a new version
REQUEST, AGREE, REFUSE, INFORM, FAILURE, NOT_UNDERSTOOD = (
    "request",
    "agree",
    "refuse",
    "inform",
    "failure",
    "not-understood",
)
PERFORMATIVES = (REQUEST, AGREE, REFUSE, INFORM, FAILURE, NOT_UNDERSTOOD)
MAX_BODY = 65536  # bytes: a task message is a few hundred; anything larger is refused unread

# The content keys each performative must carry, with their types.
_CONTENT: dict[str, dict[str, type | tuple[type, ...]]] = {
    REQUEST: {"task_id": str, "model": str, "episode": int, "time_limit_s": (int, float)},
    AGREE: {"task_id": str},
    REFUSE: {"task_id": str, "reason": str},
    INFORM: {"task_id": str, "result": dict},
    FAILURE: {"task_id": str, "reason": str},
    NOT_UNDERSTOOD: {"reason": str},
}

log = logging.getLogger("marlax.deploy.fipa")


class BadMessage(ValueError):
    """A message that does not parse or validate; ``str(error)`` is the reason."""


@dataclass(frozen=True)
class Acl:
    """One FIPA-ACL message of the request protocol.

    ``reply_by`` is a Unix time (seconds) or ``None``; ``sender`` is the bare
    JID the server delivered it from (empty on messages we build).
    """

    performative: str
    conversation_id: str
    content: Mapping[str, Any]
    reply_with: str = field(default_factory=lambda: uuid.uuid4().hex[:12])
    in_reply_to: str | None = None
    reply_by: float | None = None
    sender: str = ""

    def reply(self, performative: str, content: Mapping[str, Any]) -> Acl:
        """A reply in the same conversation, ``in-reply-to`` this message."""
        return Acl(performative, self.conversation_id, dict(content), in_reply_to=self.reply_with)


def bare(jid: Any) -> str:
    """The bare JID (``user@domain``, lower case) of a JID or its text."""
    text = str(getattr(jid, "bare", jid))
    return text.split("/", 1)[0].lower()


def _iso(when: float) -> str:
    return dt.datetime.fromtimestamp(when, dt.timezone.utc).isoformat(timespec="milliseconds")


def encode(acl: Acl, to: str, sender: str = "") -> Message:
    """The SPADE message carrying ``acl`` to ``to``."""
    check_content(acl.performative, acl.content)
    metadata = {
        "performative": acl.performative,
        "conversation-id": acl.conversation_id,
        "reply-with": acl.reply_with,
        "protocol": PROTOCOL,
        "language": LANGUAGE,
        "ontology": ONTOLOGY,
    }
    if acl.in_reply_to is not None:
        metadata["in-reply-to"] = acl.in_reply_to
    if acl.reply_by is not None:
        metadata["reply-by"] = _iso(acl.reply_by)
    body = json.dumps(dict(acl.content), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return Message(to=to, sender=sender or None, body=body, thread=acl.conversation_id, metadata=metadata)


def check_content(performative: str, content: Mapping[str, Any]) -> None:
    """Raise :class:`BadMessage` unless ``content`` has the keys ``performative`` needs."""
    if performative not in _CONTENT:
        raise BadMessage(f"performative {performative!r} is not one of {', '.join(PERFORMATIVES)}")
    if not isinstance(content, Mapping):
        raise BadMessage("content must be a JSON object")
    for key, kind in _CONTENT[performative].items():
        value = content.get(key)
        if isinstance(value, bool) or not isinstance(value, kind):
            raise BadMessage(f"{performative}: content key {key!r} missing or of the wrong type")
    if performative == REQUEST and not (
        content["episode"] >= 0 and math.isfinite(content["time_limit_s"]) and content["time_limit_s"] > 0
    ):
        raise BadMessage("request: episode must be >= 0 and time_limit_s a positive number")


def decode(msg: Message) -> Acl:
    """Parse and validate a received SPADE message; :class:`BadMessage` with the reason otherwise."""
    keys = ("protocol", "language", "ontology", "performative", "conversation-id", "reply-with")
    meta = {key: msg.get_metadata(key) for key in (*keys, "in-reply-to", "reply-by")}
    for key, want in (("protocol", PROTOCOL), ("language", LANGUAGE), ("ontology", ONTOLOGY)):
        if meta.get(key) != want:
            raise BadMessage(f"{key} must be {want!r}, got {meta.get(key)!r}")
    performative, conversation = meta.get("performative"), meta.get("conversation-id")
    if not conversation or len(conversation) > 200:
        raise BadMessage("conversation-id missing or too long")
    reply_with = meta.get("reply-with")
    if not reply_with:
        raise BadMessage("reply-with missing")
    reply_by = None
    if meta.get("reply-by") is not None:
        try:
            when = dt.datetime.fromisoformat(meta["reply-by"])
        except ValueError:
            raise BadMessage("reply-by is not an ISO 8601 time") from None
        if when.tzinfo is None:
            raise BadMessage("reply-by must carry its UTC offset")
        reply_by = when.timestamp()
    body = msg.body or ""
    if len(body.encode()) > MAX_BODY:
        raise BadMessage(f"content longer than {MAX_BODY} bytes")
    try:
        content = json.loads(body)
    except ValueError:
        raise BadMessage("content is not JSON") from None
    check_content(str(performative), content)
    return Acl(
        str(performative),
        conversation,
        content,
        reply_with=reply_with,
        in_reply_to=meta.get("in-reply-to"),
        reply_by=reply_by,
        sender=bare(msg.sender),
    )


class _Inbox(CyclicBehaviour):
    """Every message the agent receives, handed to its ``_handle`` one at a time."""

    async def run(self) -> None:
        try:
            msg = await asyncio.wait_for(self.agent.mailbox.get(), 0.5)
        except asyncio.TimeoutError:
            return
        if msg is not None:
            try:
                await self.agent._handle(msg)
            except Exception:  # one bad message must not end the agent's only inbox
                log.exception("error handling a message from %s", msg.sender)


class FipaAgent(Agent):
    """A SPADE agent on ``address`` that trusts messages from the bare JIDs in ``trusted`` only.

    Subclasses implement :meth:`on_message` and may override :meth:`on_refused`
    and :meth:`on_reconnected`. ``refused`` counts what was not acted on, by reason.
    """

    def __init__(self, jid: str, password: str, address: XmppAddress, trusted: Iterable[str]):
        super().__init__(jid, password, port=address.port, verify_security=address.ca_file is not None)
        self.address = address
        self.trusted = frozenset(bare(j) for j in trusted)
        self.refused: Counter[str] = Counter()
        self.reconnects = 0
        self.online = asyncio.Event()
        self._stopping = False
        self._reconnecting: asyncio.Task | None = None
        self.disconnected_at: float | None = None
        # SPADE gives a behaviour its queue only once the agent runs, and drops what arrives before
        # (offline messages are delivered at log-in): the agent keeps its own mailbox from the start.
        self.mailbox: asyncio.Queue[Message] = asyncio.Queue()

    def dispatch(self, msg: Message) -> list:
        self.mailbox.put_nowait(msg)
        return []

    async def setup(self) -> None:
        self.inbox = _Inbox()
        self.add_behaviour(self.inbox)

    async def _async_connect(self) -> None:
        client = self.client
        if self.address.ca_file is not None:
            # Trust this CA only (not the system's), and check the certificate names our domain.
            client.ssl_context = ssl.create_default_context(cafile=str(self.address.ca_file))
        connect = client.connect
        where = (self.address.host, self.address.port)
        # SPADE connects to the JID's domain; the server may live elsewhere (``--xmpp HOST:PORT``).
        client.connect = lambda host=None, port=None: connect(*where)
        client.add_event_handler("session_start", lambda _: self.online.set())
        client.add_event_handler("disconnected", self._on_disconnected)
        await super()._async_connect()

    async def connect(self, timeout_s: float = 15.0) -> None:
        """Start the agent (log in, registering in-band where the server allows it), bounded in time."""
        try:
            await asyncio.wait_for(self.start(auto_register=True), timeout_s)
        except asyncio.TimeoutError:
            raise MarlaxError(
                f"xmpp: {self.jid} could not log in to {self.address.host}:{self.address.port} "
                f"within {timeout_s:g} s"
            ) from None
        except Exception as error:  # SPADE's AuthenticationFailure, DisconnectedException
            raise MarlaxError(
                f"xmpp: {self.jid} could not log in to {self.address.host}:{self.address.port}: {error}"
            ) from None

    def _on_disconnected(self, _event: Any) -> None:
        self.online.clear()
        if self._stopping or not self.is_alive():
            return
        if self.disconnected_at is None:
            self.disconnected_at = time.time()
        if self._reconnecting is None:
            log.warning("%s: disconnected from the XMPP server; reconnecting", self.jid)
            self._reconnecting = asyncio.ensure_future(self._reconnect())

    async def _reconnect(self) -> None:
        """Wait until the server accepts TCP again, then log in; repeat until online or stopped."""
        delay = 0.1
        try:
            while not self._stopping and not self.online.is_set():
                if await _accepts(self.address.host, self.address.port):
                    self.client.connect()
                    try:
                        await asyncio.wait_for(self.online.wait(), 5.0)
                        break
                    except asyncio.TimeoutError:
                        self.client.cancel_connection_attempt()
                await asyncio.sleep(delay)
                delay = min(2 * delay, 1.0)
        finally:
            self._reconnecting = None
        if self.online.is_set() and not self._stopping:
            self.reconnects += 1
            log.warning("%s: reconnected to the XMPP server", self.jid)
            await self.on_reconnected()
            self.disconnected_at = None

    async def send_acl(self, to: str, acl: Acl) -> bool:
        """Send ``acl`` to ``to``; ``False`` when offline (the message may then be lost)."""
        msg = encode(acl, to, sender=str(self.jid))
        online = self.online.is_set()
        await self.inbox.send(msg)
        return online

    async def _handle(self, msg: Message) -> None:
        sender = bare(msg.sender)
        if sender not in self.trusted:
            self.refused["stranger"] += 1
            await self.on_refused(msg, sender, "stranger")
            return
        try:
            acl = decode(msg)
        except BadMessage as error:
            self.refused["malformed"] += 1
            await self.on_refused(msg, sender, f"malformed: {error}")
            return
        await self.on_message(acl)

    async def on_message(self, acl: Acl) -> None:
        """A valid message from a trusted sender."""
        raise NotImplementedError

    async def on_refused(self, msg: Message, sender: str, reason: str) -> None:
        """A message not acted on (``reason`` ``stranger`` or ``malformed: ...``); logged by default."""
        log.warning("%s: refused a message from %s (%s)", self.jid, sender, reason)

    async def on_reconnected(self) -> None:
        """Called once back online after the server dropped the connection."""

    async def shutdown(self, timeout_s: float = 5.0) -> None:
        """Stop reconnecting, leave the server and end the behaviours, bounded in time."""
        self._stopping = True
        if self._reconnecting is not None:
            self._reconnecting.cancel()
        if not self.is_alive():
            return
        try:
            await asyncio.wait_for(self.stop(), timeout_s)
        except (asyncio.TimeoutError, Exception) as error:  # a dead server must not hang the shutdown
            log.warning("%s: stopping: %r", self.jid, error)
            self.client.abort()


async def _accepts(host: str, port: int, timeout_s: float = 1.0) -> bool:
    try:
        _, writer = await asyncio.wait_for(asyncio.open_connection(host, port), timeout_s)
    except (OSError, asyncio.TimeoutError):
        return False
    writer.close()
    with contextlib.suppress(OSError):
        await writer.wait_closed()
    return True


def stop_signal(stop_event: threading.Event | None = None) -> asyncio.Event:
    """An event of the running loop, set by SIGTERM, SIGINT or (from another thread) ``stop_event``:
    how an agent process learns to shut down in order."""
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for signum in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(signum, stop.set)
    if stop_event is not None:
        threading.Thread(
            target=lambda: (stop_event.wait(), loop.call_soon_threadsafe(stop.set)), daemon=True
        ).start()
    return stop


def agent_main(parser: argparse.ArgumentParser, argv: list[str] | None, start: Callable[..., object]) -> int:
    """An agent process's command line: ``--config`` and ``--xmpp`` beside the agent's own options
    in ``parser``; ``start(fleet, args)`` runs the agent. A bad fleet file or option is one line on
    stderr and exit status 2."""
    from marlax.deploy import fleet as fleet_file
    from marlax.deploy import xmpp

    parser.add_argument("--config", required=True, type=Path, help="the fleet file (YAML)")
    parser.add_argument("--xmpp", help="HOST:PORT of an existing XMPP server, instead of the fleet file's")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, stream=sys.stderr, format="%(name)s %(levelname)s %(message)s")
    try:
        start(xmpp.with_xmpp(fleet_file.load(args.config), args.xmpp), args)
    except MarlaxError as error:
        print(f"error: {error}", file=sys.stderr, flush=True)
        return 2
    return 0
