"""Authenticated UDP datagrams between the tracker, the arena, the drivers and the robots.

Every datagram is one frame (network byte order)::

    version  u8      PROTOCOL_VERSION (1)
    kind     u8      POSITIONS, CAMERA_FRAME, MOTION, ARENA_RESET or ARENA_ACK
    sender   16 B    the sender's name, ASCII, NUL-padded ("tracker", "arena", "robot0", ...)
    seq      u64     strictly increasing per sender; starts at the sender's start time in ns,
                     so a restarted sender continues above what it sent before
    stamp    f64     send time, seconds since the Unix epoch
    length   u32     payload length in bytes
    payload  JSON    compact UTF-8 JSON object, the message's fields
    mac      32 B    HMAC-SHA256 with the fleet key over everything before it

A :class:`Receiver` parses, then authenticates, then validates, and returns a
message only when every step passes; anything else is dropped and counted in
``Receiver.dropped`` by reason:

* ``truncated``: shorter than a header and a MAC, or shorter than its length says;
* ``malformed``: wrong version, unknown or unexpected kind, trailing bytes, a sender
  name that is not ASCII, or (once authenticated) a payload that is not the kind's message;
* ``unauthenticated``: the MAC does not match (a sender without the key, a changed byte);
* ``out_of_window``: the stamp is further than ``window_s`` from the receiver's clock;
* ``replayed``: the sequence number is not newer than the last accepted from that sender.

This module runs on the robots: it imports neither JAX nor anything that does.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import math
import struct
import time
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, ClassVar

PROTOCOL_VERSION = 1
POSITIONS, CAMERA_FRAME, MOTION, ARENA_RESET, ARENA_ACK = 1, 2, 3, 4, 5
HEADER = struct.Struct("!BB16sQdI")
MAC_BYTES = 32
MAX_DATAGRAM = 65507  # the largest UDP payload over IPv4
DEFAULT_WINDOW_S = 1.0  # accepted clock difference between sender and receiver
DROP_REASONS = ("unauthenticated", "malformed", "truncated", "replayed", "out_of_window")


class MessageError(ValueError):
    """A payload that is not a valid message of its kind."""


def _number(payload: dict, key: str) -> float:
    value = payload.get(key)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise MessageError(f"{key} must be a finite number")
    return float(value)


def _index(payload: dict, key: str = "index") -> int:
    value = payload.get(key)
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < 256:
        raise MessageError(f"{key} must be an integer 0-255")
    return value


def _heading(payload: dict) -> float | None:
    if payload.get("heading") is None:
        return None
    return _number(payload, "heading")


def _fields(payload: Any, allowed: Iterable[str]) -> dict:
    if not isinstance(payload, dict):
        raise MessageError("payload must be an object")
    extra = set(payload) - set(allowed)
    if extra:
        raise MessageError(f"unknown fields {sorted(extra)}")
    return payload


def _robot_list(payload: dict) -> list:
    robots = payload.get("robots")
    if not isinstance(robots, list) or len(robots) > 64:
        raise MessageError("robots must be a list of at most 64 entries")
    return robots


@dataclass(frozen=True)
class RobotPosition:
    """One robot as the camera saw it: agent ``index``, ``(x, y)`` px, ``heading`` (radians
    from +x towards +y) when known, and ``stamp``, the capture time (Unix seconds)."""

    index: int
    x: float
    y: float
    heading: float | None
    stamp: float

    def to_payload(self) -> dict:
        return {"index": self.index, "x": self.x, "y": self.y, "heading": self.heading, "stamp": self.stamp}

    @classmethod
    def from_payload(cls, payload: Any) -> RobotPosition:
        p = _fields(payload, ("index", "x", "y", "heading", "stamp"))
        return cls(_index(p), _number(p, "x"), _number(p, "y"), _heading(p), _number(p, "stamp"))


@dataclass(frozen=True)
class Positions:
    """The tracker's publication: the latest fresh position of each robot it has seen."""

    KIND: ClassVar[int] = POSITIONS
    robots: tuple[RobotPosition, ...]

    def to_payload(self) -> dict:
        return {"robots": [r.to_payload() for r in self.robots]}

    @classmethod
    def from_payload(cls, payload: Any) -> Positions:
        p = _fields(payload, ("robots",))
        robots = tuple(RobotPosition.from_payload(r) for r in _robot_list(p))
        if len({r.index for r in robots}) != len(robots):
            raise MessageError("a robot index appears twice")
        return cls(robots)


@dataclass(frozen=True)
class CameraFrame:
    """One camera frame from the arena: every robot seen at capture time ``stamp``."""

    KIND: ClassVar[int] = CAMERA_FRAME
    stamp: float
    robots: tuple[RobotPosition, ...]

    def to_payload(self) -> dict:
        return {"stamp": self.stamp, "robots": [r.to_payload() for r in self.robots]}

    @classmethod
    def from_payload(cls, payload: Any) -> CameraFrame:
        p = _fields(payload, ("stamp", "robots"))
        robots = tuple(RobotPosition.from_payload(r) for r in _robot_list(p))
        if len({r.index for r in robots}) != len(robots):
            raise MessageError("a robot index appears twice")
        return cls(_number(p, "stamp"), robots)


@dataclass(frozen=True)
class Motion:
    """A driver's command to robot ``index``: move ``step_px`` along the unit ``heading``
    ``(hx, hy)``, or stop (``step_px`` 0, ``heading`` ``None``)."""

    KIND: ClassVar[int] = MOTION
    index: int
    heading: tuple[float, float] | None
    step_px: float

    def to_payload(self) -> dict:
        heading = None if self.heading is None else [self.heading[0], self.heading[1]]
        return {"index": self.index, "heading": heading, "step_px": self.step_px}

    @classmethod
    def from_payload(cls, payload: Any) -> Motion:
        p = _fields(payload, ("index", "heading", "step_px"))
        step = _number(p, "step_px")
        if step < 0:
            raise MessageError("step_px must be at least 0")
        heading = p.get("heading")
        if heading is None:
            if step != 0:
                raise MessageError("a move needs a heading")
            return cls(_index(p), None, 0.0)
        if not isinstance(heading, list) or len(heading) != 2:
            raise MessageError("heading must be [hx, hy]")
        hx, hy = (_number({"h": h}, "h") for h in heading)
        if abs(math.hypot(hx, hy) - 1.0) > 1e-3:
            raise MessageError("heading must be a unit vector")
        return cls(_index(p), (hx, hy), step)


@dataclass(frozen=True)
class ArenaReset:
    """Put the robots at ``positions`` (``[N][2]`` px, robot ``i`` at row ``i``) for ``episode``."""

    KIND: ClassVar[int] = ARENA_RESET
    episode: int
    positions: tuple[tuple[float, float], ...]

    def to_payload(self) -> dict:
        return {"episode": self.episode, "positions": [list(p) for p in self.positions]}

    @classmethod
    def from_payload(cls, payload: Any) -> ArenaReset:
        p = _fields(payload, ("episode", "positions"))
        episode = p.get("episode")
        if isinstance(episode, bool) or not isinstance(episode, int) or episode < 0:
            raise MessageError("episode must be an integer >= 0")
        rows = p.get("positions")
        if not isinstance(rows, list) or not rows or len(rows) > 64:
            raise MessageError("positions must be a non-empty list")
        positions = []
        for row in rows:
            if not isinstance(row, list) or len(row) != 2:
                raise MessageError("each position must be [x, y]")
            positions.append(tuple(_number({"v": v}, "v") for v in row))
        return cls(episode, tuple(positions))


@dataclass(frozen=True)
class ArenaAck:
    """The arena's answer to an :class:`ArenaReset`: the episode now running."""

    KIND: ClassVar[int] = ARENA_ACK
    episode: int

    def to_payload(self) -> dict:
        return {"episode": self.episode}

    @classmethod
    def from_payload(cls, payload: Any) -> ArenaAck:
        p = _fields(payload, ("episode",))
        episode = p.get("episode")
        if isinstance(episode, bool) or not isinstance(episode, int) or episode < 0:
            raise MessageError("episode must be an integer >= 0")
        return cls(episode)


Message = Positions | CameraFrame | Motion | ArenaReset | ArenaAck
MESSAGES: dict[int, type] = {m.KIND: m for m in (Positions, CameraFrame, Motion, ArenaReset, ArenaAck)}


@dataclass(frozen=True)
class Envelope:
    """An accepted datagram: who sent it, its sequence number and stamp, and the message."""

    sender: str
    seq: int
    stamp: float
    message: Message


def _sender_bytes(sender: str) -> bytes:
    raw = sender.encode("ascii")
    if not 0 < len(raw) <= 16:
        raise ValueError(f"a sender name must be 1-16 ASCII characters, got {sender!r}")
    return raw.ljust(16, b"\0")


def encode(message: Message, key: bytes, sender: str, seq: int, stamp: float) -> bytes:
    """The datagram carrying ``message`` (see the module docstring), MAC'd with ``key``."""
    payload = json.dumps(message.to_payload(), separators=(",", ":"), allow_nan=False).encode()
    head = HEADER.pack(PROTOCOL_VERSION, message.KIND, _sender_bytes(sender), seq, stamp, len(payload))
    body = head + payload
    if len(body) + MAC_BYTES > MAX_DATAGRAM:
        raise ValueError(f"a message of {len(body) + MAC_BYTES} bytes does not fit one datagram")
    return body + hmac.new(key, body, hashlib.sha256).digest()


class Sender:
    """Encodes messages as one named sender, numbering them.

    The first sequence number is the start time in nanoseconds, so numbers keep
    rising across restarts of the sender (a receiver that saw the previous run
    still accepts the new one, and still refuses its old datagrams).
    """

    def __init__(self, key: bytes, name: str, clock: Callable[[], float] = time.time):
        _sender_bytes(name)
        self.key, self.name, self.clock = key, name, clock
        self.seq = time.time_ns()

    def pack(self, message: Message) -> bytes:
        self.seq += 1
        return encode(message, self.key, self.name, self.seq, self.clock())


class Receiver:
    """Parses, authenticates and validates datagrams; counts and drops what fails.

    ``kinds`` limits the message kinds this receiver accepts (a kind outside it is
    ``malformed``: it has no meaning on this socket). ``clock`` gives the time
    (Unix seconds) the stamps are compared to.
    """

    def __init__(
        self,
        key: bytes,
        kinds: Iterable[int] | None = None,
        window_s: float = DEFAULT_WINDOW_S,
        clock: Callable[[], float] = time.time,
    ):
        self.key, self.window_s, self.clock = key, float(window_s), clock
        self.kinds = frozenset(MESSAGES if kinds is None else kinds)
        self.dropped: Counter[str] = Counter({reason: 0 for reason in DROP_REASONS})
        self.accepted = 0
        self._last_seq: dict[str, int] = {}

    def receive(self, data: bytes, now: float | None = None) -> Envelope | None:
        """The accepted datagram ``data`` as an :class:`Envelope`, or ``None`` (dropped and counted)."""
        reason, envelope = self._check(data, self.clock() if now is None else now)
        if envelope is None:
            self.dropped[reason] += 1
            return None
        self._last_seq[envelope.sender] = envelope.seq
        self.accepted += 1
        return envelope

    def _check(self, data: bytes, now: float) -> tuple[str, Envelope | None]:
        if len(data) < HEADER.size + MAC_BYTES:
            return "truncated", None
        version, kind, raw_sender, seq, stamp, length = HEADER.unpack_from(data)
        if version != PROTOCOL_VERSION or kind not in self.kinds:
            return "malformed", None
        end = HEADER.size + length
        if len(data) < end + MAC_BYTES:
            return "truncated", None
        if len(data) > end + MAC_BYTES:
            return "malformed", None
        expected = hmac.new(self.key, data[:end], hashlib.sha256).digest()
        if not hmac.compare_digest(expected, data[end:]):
            return "unauthenticated", None
        try:
            sender = raw_sender.rstrip(b"\0").decode("ascii")
        except UnicodeDecodeError:
            return "malformed", None
        if not sender or not math.isfinite(stamp):
            return "malformed", None
        if abs(now - stamp) > self.window_s:
            return "out_of_window", None
        if seq <= self._last_seq.get(sender, -1):
            return "replayed", None
        try:
            message = MESSAGES[kind].from_payload(json.loads(data[HEADER.size : end].decode("utf-8")))
        except (MessageError, ValueError, RecursionError):
            return "malformed", None
        return "", Envelope(sender, seq, stamp, message)
