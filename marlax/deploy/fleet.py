"""The fleet file: addresses, robots, keys' locations and rates of one deployment.

:func:`load` reads the YAML file into a frozen :class:`Fleet`; every bad entry
(a wrong type, a value out of range, an unknown or missing key) raises a
:class:`~marlax.errors.MarlaxError` with one line naming the key path and what
is allowed. Secrets (the fleet key, XMPP passwords) are never stored in the
file itself: an entry names a file (``{file: fleet.key}``, relative to the
fleet file's folder) or an environment variable (``{env: NAME}``), read on use
by :func:`read_secret`. :func:`write_demo_fleet` writes a loopback fleet with
a fresh random key and free ports, for demos and tests.

This module runs on the robots: it imports neither JAX nor anything that does.
"""

from __future__ import annotations

import ipaddress
import math
import os
import re
import secrets
import socket
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import yaml

from marlax.errors import MarlaxError, suggest

NUM_ROBOTS = 2  # the deployed world, base_goal_continuous-v0, has two robots
DRIVERS = ("emulator", "sphero")
MIN_KEY_BYTES = 16
_NAME = re.compile(r"^[A-Za-z0-9_-]{1,16}$")


@dataclass(frozen=True)
class SecretRef:
    """Where a secret lives: ``source`` ``"file"`` (a path) or ``"env"`` (a variable name).

    ``where`` is the key path in the fleet file, so errors on reading it name the entry.
    """

    source: str
    value: str
    where: str


@dataclass(frozen=True)
class ArenaConfig:
    """The emulated arena (camera and robots in one process)."""

    host: str = "127.0.0.1"
    command_port: int = 47100  # UDP: drivers' motion commands and resets in
    size: float = 400.0  # side of the square arena (px)
    actuation_noise_px: float = 1.0  # standard deviation of the Gaussian error of each move (px)
    jitter_px: float = 0.5  # standard deviation of the sensing noise on reported positions (px)
    latency_ms: float = 0.0  # delay of camera frames to the tracker
    loss: float = 0.0  # probability that a camera frame is lost
    speed_px_s: float = 200.0  # how fast a robot executes a move
    seed: int = 0
    trajectory_log: Path = Path("arena.jsonl")  # ground truth positions, collisions and resets


@dataclass(frozen=True)
class TrackerConfig:
    """The tracker: camera frames in, every robot's position out."""

    host: str = "127.0.0.1"
    camera_port: int = 47101  # UDP: camera frames in
    rate_hz: float = 30.0  # how often positions are published


@dataclass(frozen=True)
class SpheroConfig:
    """A Sphero robot's Bluetooth name."""

    name: str


@dataclass(frozen=True)
class RobotConfig:
    """One robot: its agent index in the trained world, where positions reach it, its driver."""

    name: str
    index: int
    host: str
    tracker_port: int  # UDP: where the tracker sends positions for this robot
    driver: str  # "emulator" or "sphero"
    jid: str  # its XMPP address (default ``<name>@<domain>``)
    sphero: SpheroConfig | None = None
    password: SecretRef | None = None


@dataclass(frozen=True)
class SafetyConfig:
    """The robots' safety rules and control rate."""

    stale_ms: float = 200.0  # positions older than this make a robot stop and hold
    control_hz: float = 10.0  # how often a robot decides a move

    @property
    def stale_s(self) -> float:
        """The stale age in seconds."""
        return self.stale_ms / 1000.0

    @property
    def control_period_s(self) -> float:
        """One control period in seconds."""
        return 1.0 / self.control_hz


@dataclass(frozen=True)
class XmppConfig:
    """The XMPP server the agents connect to."""

    host: str = "127.0.0.1"
    port: int = 5222
    domain: str = "localhost"
    ca_file: Path | None = None  # verify the server's certificate against it; None: do not verify (demo only)


@dataclass(frozen=True)
class BrokerConfig:
    """The broker agent."""

    jid: str
    password: SecretRef | None = None
    task_log: Path = Path("tasks.jsonl")
    reply_by_s: float = 5.0  # FIPA reply-by for agree/refuse
    task_timeout_s: float = 30.0  # deadline for inform/failure after agree
    retries: int = 2
    stay_s: float = 0.5  # how long a robot stays at the goal before returning


@dataclass(frozen=True)
class Fleet:
    """A whole fleet file. Relative paths in it are resolved against ``base_dir``."""

    key: SecretRef
    tracker: TrackerConfig
    robots: tuple[RobotConfig, ...]
    safety: SafetyConfig
    xmpp: XmppConfig
    broker: BrokerConfig
    models: Mapping[str, Path] = field(default_factory=lambda: MappingProxyType({}))
    arena: ArenaConfig | None = None
    base_dir: Path = Path(".")

    def robot(self, name: str) -> RobotConfig:
        """The robot called ``name``; a :class:`MarlaxError` naming the robots otherwise."""
        for robot in self.robots:
            if robot.name == name:
                return robot
        names = [r.name for r in self.robots]
        raise MarlaxError(
            f"fleet: no robot {name!r}; the robots are {', '.join(names)}{suggest(name, names)}"
        )

    def robot_at(self, index: int) -> RobotConfig:
        """The robot with agent index ``index``."""
        for robot in self.robots:
            if robot.index == index:
                return robot
        raise MarlaxError(f"fleet: no robot with index {index}")

    def model(self, name: str) -> Path:
        """The export directory of model ``name``."""
        if name not in self.models:
            names = sorted(self.models)
            raise MarlaxError(
                f"fleet: no model {name!r}; models are {', '.join(names) or 'none'}{suggest(name, names)}"
            )
        return self.models[name]

    def fleet_key(self) -> bytes:
        """The HMAC key (at least 16 bytes)."""
        key = read_secret(self.key, self.base_dir)
        if len(key) < MIN_KEY_BYTES:
            raise MarlaxError(
                f"{self.key.where}: the fleet key must be at least {MIN_KEY_BYTES} bytes, got {len(key)}"
            )
        return key


def read_secret(spec: SecretRef | Mapping[str, str] | None, base_dir: Path | str = ".") -> bytes:
    """The bytes of a secret entry ``{file: PATH}`` or ``{env: NAME}``.

    A file's content is taken with trailing whitespace (a final newline) removed,
    so secrets are text; a relative path resolves against ``base_dir``.
    """
    if spec is None:
        raise MarlaxError(
            "fleet: a secret is required here ({file: PATH} or {env: NAME}) but none is configured"
        )
    if not isinstance(spec, SecretRef):
        spec = _secret(dict(spec), "secret")
    if spec.source == "env":
        value = os.environ.get(spec.value)
        if not value:
            raise MarlaxError(f"{spec.where}: environment variable {spec.value} is not set or empty")
        return value.encode()
    path = Path(spec.value)
    if not path.is_absolute():
        path = Path(base_dir) / path
    try:
        data = path.read_bytes().rstrip()
    except OSError as error:
        raise MarlaxError(f"{spec.where}: cannot read {path}: {error.strerror}") from None
    if not data:
        raise MarlaxError(f"{spec.where}: {path} is empty")
    return data


def load(path: Path | str) -> Fleet:
    """Read and check a fleet file (YAML); see the module docstring."""
    path = Path(path)
    try:
        raw = yaml.safe_load(path.read_text())
    except OSError as error:
        raise MarlaxError(f"fleet file {path}: cannot read: {error.strerror}") from None
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise MarlaxError(f"fleet file {path}: not valid YAML{where}") from None
    try:
        return _fleet(raw, path.resolve().parent)
    except MarlaxError as error:
        raise MarlaxError(f"{path.name}: {error}") from None


def parse(raw: Any, base_dir: Path | str = ".") -> Fleet:
    """Check an already-parsed fleet mapping (as :func:`load` does for a file)."""
    return _fleet(raw, Path(base_dir).resolve())


class _Section:
    """Typed reads from one mapping of the fleet file; ``done`` refuses the keys left over."""

    def __init__(self, raw: Any, where: str, allowed: tuple[str, ...]):
        if raw is None:
            raw = {}
        if not isinstance(raw, dict):
            raise MarlaxError(f"{where or 'fleet'}: must be a mapping, got {_kind(raw)}")
        self.raw, self.where, self.allowed = dict(raw), where, allowed
        for key in self.raw:
            if key not in allowed:
                hint = suggest(str(key), allowed)
                raise MarlaxError(f"{self._path(key)}: unknown key; allowed: {', '.join(allowed)}{hint}")

    def _path(self, key: Any) -> str:
        return f"{self.where}.{key}" if self.where else str(key)

    def has(self, key: str) -> bool:
        return self.raw.get(key) is not None

    def get(self, key: str) -> Any:
        return self.raw.get(key)

    def required(self, key: str) -> Any:
        if self.raw.get(key) is None:
            raise MarlaxError(f"{self._path(key)}: required")
        return self.raw[key]

    def string(self, key: str, default: str | None = None) -> str:
        value = self.raw.get(key, default)
        if value is None:
            raise MarlaxError(f"{self._path(key)}: required (a string)")
        if not isinstance(value, str) or not value:
            raise MarlaxError(f"{self._path(key)}: must be a non-empty string, got {_kind(value)}")
        return value

    def host(self, key: str, default: str = "127.0.0.1") -> str:
        value = self.string(key, default)
        try:
            address = ipaddress.ip_address(value)
        except ValueError:
            return value  # a host name
        if address.is_multicast or address.is_unspecified or value == "255.255.255.255":
            raise MarlaxError(f"{self._path(key)}: must be a unicast address, got {value}")
        return value

    def number(self, key: str, default: float, low: float, high: float = math.inf, open_low=False) -> float:
        value = self.raw.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise MarlaxError(f"{self._path(key)}: must be a number, got {_kind(value)}")
        if value < low or value > high or (open_low and value == low):
            low_text = f"> {low:g}" if open_low else f">= {low:g}"
            high_text = f" and <= {high:g}" if math.isfinite(high) else ""
            raise MarlaxError(f"{self._path(key)}: must be {low_text}{high_text}, got {value:g}")
        return float(value)

    def integer(self, key: str, default: int | None, low: int, high: int) -> int:
        value = self.raw.get(key, default)
        if value is None:
            raise MarlaxError(f"{self._path(key)}: required (an integer {low}-{high})")
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
            raise MarlaxError(f"{self._path(key)}: must be an integer {low}-{high}, got {value!r}")
        return value

    def port(self, key: str, default: int | None = None) -> int:
        return self.integer(key, default, 1, 65535)

    def path(self, key: str, default: str | None, base_dir: Path) -> Path | None:
        value = self.raw.get(key, default)
        if value is None:
            return None
        if not isinstance(value, str) or not value:
            raise MarlaxError(f"{self._path(key)}: must be a path (a string), got {_kind(value)}")
        path = Path(value)
        return path if path.is_absolute() else base_dir / path

    def secret(self, key: str) -> SecretRef | None:
        value = self.raw.get(key)
        return None if value is None else _secret(value, self._path(key))


def _kind(value: Any) -> str:
    if isinstance(value, str):
        return repr(value) if len(value) <= 40 else "a long string"
    if isinstance(value, bool | int | float) or value is None:
        return repr(value)
    return f"a {type(value).__name__}"


def _secret(raw: Any, where: str) -> SecretRef:
    if not isinstance(raw, dict) or len(raw) != 1 or next(iter(raw)) not in ("file", "env"):
        raise MarlaxError(f"{where}: must be {{file: PATH}} or {{env: NAME}}, got {_kind(raw)}")
    source, value = next(iter(raw.items()))
    if not isinstance(value, str) or not value:
        raise MarlaxError(f"{where}.{source}: must be a non-empty string, got {_kind(value)}")
    return SecretRef(source=source, value=value, where=where)


def _fleet(raw: Any, base_dir: Path) -> Fleet:
    top = _Section(raw, "", ("key", "arena", "tracker", "robots", "models", "safety", "xmpp", "broker"))
    key = _secret(top.required("key"), "key")
    arena = _arena(top.get("arena"), base_dir) if top.has("arena") else None
    tracker = _tracker(top.get("tracker"))
    safety = _safety(top.get("safety"))
    xmpp = _xmpp(top.get("xmpp"), base_dir)
    robots = _robots(top.required("robots"), xmpp.domain)
    fleet = Fleet(
        key=key,
        arena=arena,
        tracker=tracker,
        robots=robots,
        models=_models(top.get("models"), base_dir),
        safety=safety,
        xmpp=xmpp,
        broker=_broker(top.get("broker"), xmpp.domain, base_dir),
        base_dir=base_dir,
    )
    _check_ports(fleet)
    return fleet


def _arena(raw: Any, base_dir: Path) -> ArenaConfig:
    s = _Section(raw, "arena", tuple(ArenaConfig.__dataclass_fields__))
    d = ArenaConfig()
    return ArenaConfig(
        host=s.host("host", d.host),
        command_port=s.port("command_port", d.command_port),
        size=s.number("size", d.size, 0.0, open_low=True),
        actuation_noise_px=s.number("actuation_noise_px", d.actuation_noise_px, 0.0),
        jitter_px=s.number("jitter_px", d.jitter_px, 0.0),
        latency_ms=s.number("latency_ms", d.latency_ms, 0.0, 10_000.0),
        loss=s.number("loss", d.loss, 0.0, 1.0),
        speed_px_s=s.number("speed_px_s", d.speed_px_s, 0.0, open_low=True),
        seed=s.integer("seed", d.seed, 0, 2**32 - 1),
        trajectory_log=s.path("trajectory_log", str(d.trajectory_log), base_dir),
    )


def _tracker(raw: Any) -> TrackerConfig:
    s = _Section(raw, "tracker", tuple(TrackerConfig.__dataclass_fields__))
    d = TrackerConfig()
    return TrackerConfig(
        host=s.host("host", d.host),
        camera_port=s.port("camera_port", d.camera_port),
        rate_hz=s.number("rate_hz", d.rate_hz, 0.0, 1000.0, open_low=True),
    )


def _safety(raw: Any) -> SafetyConfig:
    s = _Section(raw, "safety", tuple(SafetyConfig.__dataclass_fields__))
    d = SafetyConfig()
    return SafetyConfig(
        stale_ms=s.number("stale_ms", d.stale_ms, 0.0, 60_000.0, open_low=True),
        control_hz=s.number("control_hz", d.control_hz, 0.0, 1000.0, open_low=True),
    )


def _xmpp(raw: Any, base_dir: Path) -> XmppConfig:
    s = _Section(raw, "xmpp", tuple(XmppConfig.__dataclass_fields__))
    d = XmppConfig()
    return XmppConfig(
        host=s.host("host", d.host),
        port=s.port("port", d.port),
        domain=s.string("domain", d.domain),
        ca_file=s.path("ca_file", None, base_dir),
    )


def _broker(raw: Any, domain: str, base_dir: Path) -> BrokerConfig:
    s = _Section(raw, "broker", tuple(BrokerConfig.__dataclass_fields__))
    d = BrokerConfig(jid="")
    return BrokerConfig(
        jid=_jid(s.string("jid", f"broker@{domain}"), "broker.jid"),
        password=s.secret("password"),
        task_log=s.path("task_log", str(d.task_log), base_dir),
        reply_by_s=s.number("reply_by_s", d.reply_by_s, 0.0, open_low=True),
        task_timeout_s=s.number("task_timeout_s", d.task_timeout_s, 0.0, open_low=True),
        retries=s.integer("retries", d.retries, 0, 100),
        stay_s=s.number("stay_s", d.stay_s, 0.0),
    )


def _jid(value: str, where: str) -> str:
    if value.count("@") != 1 or value.startswith("@") or value.endswith("@") or " " in value:
        raise MarlaxError(f"{where}: must be an XMPP address user@domain, got {value!r}")
    return value


def _robots(raw: Any, domain: str) -> tuple[RobotConfig, ...]:
    if not isinstance(raw, list):
        raise MarlaxError(f"robots: must be a list of {NUM_ROBOTS} robots, got {_kind(raw)}")
    if len(raw) != NUM_ROBOTS:
        raise MarlaxError(
            f"robots: must list exactly {NUM_ROBOTS} robots (the two-robot world), got {len(raw)}"
        )
    robots = []
    for i, item in enumerate(raw):
        where = f"robots[{i}]"
        s = _Section(
            item, where, ("name", "index", "host", "tracker_port", "driver", "sphero", "password", "jid")
        )
        name = s.string("name")
        if not _NAME.match(name):
            raise MarlaxError(f"{where}.name: must be 1-16 letters, digits, '_' or '-', got {name!r}")
        driver = s.string("driver", "emulator")
        if driver not in DRIVERS:
            raise MarlaxError(f"{where}.driver: must be one of {', '.join(DRIVERS)}, got {driver!r}")
        sphero = None
        if s.has("sphero"):
            if driver != "sphero":
                raise MarlaxError(f"{where}.sphero: only allowed with driver: sphero")
            sphero = SpheroConfig(name=_Section(s.get("sphero"), f"{where}.sphero", ("name",)).string("name"))
        elif driver == "sphero":
            raise MarlaxError(f"{where}.sphero: required with driver: sphero ({{name: BLUETOOTH_NAME}})")
        robots.append(
            RobotConfig(
                name=name,
                index=s.integer("index", None, 0, NUM_ROBOTS - 1),
                host=s.host("host"),
                tracker_port=s.port("tracker_port"),
                driver=driver,
                sphero=sphero,
                password=s.secret("password"),
                jid=_jid(s.string("jid", f"{name}@{domain}"), f"{where}.jid"),
            )
        )
    for field_name in ("name", "index", "jid"):
        values = [getattr(r, field_name) for r in robots]
        for i, value in enumerate(values):
            if value in values[:i]:
                raise MarlaxError(f"robots[{i}].{field_name}: {value!r} is already used by another robot")
    return tuple(robots)


def _models(raw: Any, base_dir: Path) -> Mapping[str, Path]:
    if raw is None:
        return MappingProxyType({})
    if not isinstance(raw, dict):
        raise MarlaxError(f"models: must be a mapping of model name to export directory, got {_kind(raw)}")
    models = {}
    for name, value in raw.items():
        if not isinstance(name, str) or not _NAME.match(name):
            raise MarlaxError(f"models: a model name must be 1-16 letters, digits, '_' or '-', got {name!r}")
        if not isinstance(value, str) or not value:
            raise MarlaxError(f"models.{name}: must be an export directory (a string), got {_kind(value)}")
        path = Path(value)
        models[name] = path if path.is_absolute() else base_dir / path
    return MappingProxyType(models)


def _check_ports(fleet: Fleet) -> None:
    """Every UDP socket the fleet binds must have its own (host, port)."""
    taken: dict[tuple[str, int], str] = {}
    bound = [("tracker.camera_port", fleet.tracker.host, fleet.tracker.camera_port)]
    if fleet.arena is not None:
        bound.append(("arena.command_port", fleet.arena.host, fleet.arena.command_port))
    bound += [(f"robots[{i}].tracker_port", r.host, r.tracker_port) for i, r in enumerate(fleet.robots)]
    for where, host, port in bound:
        if (host, port) in taken:
            raise MarlaxError(f"{where}: {host}:{port} is already used by {taken[host, port]}")
        taken[host, port] = where


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    """A port on 127.0.0.1 the OS reports free (``kind``: UDP by default, or ``socket.SOCK_STREAM``)."""
    return free_ports([kind])[0]


def free_ports(kinds: Sequence[int], avoid: Collection[int] = ()) -> list[int]:
    """Distinct free ports on 127.0.0.1, one per socket kind in ``kinds``, none in ``avoid``.

    The sockets stay bound until every port is drawn, so the OS cannot hand one number out twice;
    a UDP and a TCP socket may still get the same number, which is drawn again (a fleet's entries
    must not share a port whatever their protocol)."""
    sockets: list[socket.socket] = []
    ports: list[int] = []
    try:
        for kind in kinds:
            while True:
                sock = socket.socket(socket.AF_INET, kind)
                sockets.append(sock)
                sock.bind(("127.0.0.1", 0))
                port = sock.getsockname()[1]
                if port not in ports and port not in avoid:
                    break
            ports.append(port)
        return ports
    finally:
        for sock in sockets:
            sock.close()


def write_demo_fleet(
    folder: Path | str,
    *,
    command_port: int | None = None,
    camera_port: int | None = None,
    tracker_ports: tuple[int, int] | None = None,
    xmpp_port: int | None = None,
    models: Mapping[str, str] | None = None,
    arena: Mapping[str, Any] | None = None,
    tracker: Mapping[str, Any] | None = None,
    safety: Mapping[str, Any] | None = None,
    broker: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``folder/fleet.yaml``: a loopback fleet with random secrets and free ports.

    Writes ``fleet.key`` (32 random bytes as hex text) and random XMPP passwords
    (``broker.password``, ``robot0.password``, ``robot1.password``) beside it,
    readable by the owner only. Ports left ``None`` are taken free from the OS;
    ``arena``, ``tracker``, ``safety`` and ``broker`` add or override entries of
    those sections. Returns the fleet file's path (checked by :func:`load`).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for name, size in (
        ("fleet.key", 32),
        ("broker.password", 16),
        ("robot0.password", 16),
        ("robot1.password", 16),
    ):
        _write_private(folder / name, secrets.token_hex(size) + "\n")
    # Five ports drawn at once (four UDP, then XMPP's TCP), none equal to another or to a given one.
    given = [p for p in (command_port, camera_port, xmpp_port, *(tracker_ports or ())) if p]
    drawn = free_ports([socket.SOCK_DGRAM] * 4 + [socket.SOCK_STREAM], avoid=given)
    tracker_ports = tracker_ports or (drawn[0], drawn[1])
    command_port, camera_port = command_port or drawn[2], camera_port or drawn[3]
    xmpp_port = xmpp_port or drawn[4]
    config = {
        "key": {"file": "fleet.key"},
        "arena": {
            "host": "127.0.0.1",
            "command_port": command_port,
            "trajectory_log": "arena.jsonl",
            **(arena or {}),
        },
        "tracker": {"host": "127.0.0.1", "camera_port": camera_port, **(tracker or {})},
        "robots": [
            {
                "name": f"robot{i}",
                "index": i,
                "host": "127.0.0.1",
                "tracker_port": tracker_ports[i],
                "driver": "emulator",
                "password": {"file": f"robot{i}.password"},
            }
            for i in range(NUM_ROBOTS)
        ],
        "models": dict(models or {"outbound": "exports/outbound", "return": "exports/return"}),
        "safety": {"stale_ms": 200.0, "control_hz": 10.0, **(safety or {})},
        "xmpp": {
            "host": "127.0.0.1",
            "port": xmpp_port,
            "domain": "localhost",
            "ca_file": None,
        },
        "broker": {"password": {"file": "broker.password"}, "task_log": "tasks.jsonl", **(broker or {})},
    }
    path = folder / "fleet.yaml"
    _write_private(path, yaml.safe_dump(config, sort_keys=False))
    load(path)
    return path


def _write_private(path: Path, text: str) -> None:
    """Write ``text`` atomically, readable by the owner only."""
    tmp = path.with_name(f".{path.name}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as handle:
        handle.write(text)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)
