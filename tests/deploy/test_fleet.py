"""The fleet file: what it reads, and a one-line error naming the key path for every bad entry."""

from __future__ import annotations

import copy
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from marlax.deploy import fleet
from marlax.errors import MarlaxError
from tests.deploy.udp_processes import ROOT


@pytest.fixture
def demo(tmp_path: Path) -> Path:
    return fleet.write_demo_fleet(tmp_path, models={"outbound": "exp/out", "return": "exp/ret"})


def test_demo_fleet_loads_with_loopback_addresses_defaults_and_resolved_paths(demo: Path):
    f = fleet.load(demo)
    assert [r.name for r in f.robots] == ["robot0", "robot1"]
    assert [r.index for r in f.robots] == [0, 1]
    assert {r.host for r in f.robots} == {f.tracker.host, f.arena.host, f.xmpp.host} == {"127.0.0.1"}
    ports = [f.arena.command_port, f.tracker.camera_port, *(r.tracker_port for r in f.robots)]
    assert len(set(ports)) == 4
    assert f.tracker.rate_hz == 30.0 and f.safety.stale_ms == 200.0 and f.safety.control_hz == 10.0
    assert f.arena.speed_px_s == 200.0 and f.arena.loss == 0.0
    assert f.arena.trajectory_log == demo.parent / "arena.jsonl"
    assert f.models["return"] == demo.parent / "exp/ret" and f.model("outbound") == demo.parent / "exp/out"
    assert f.robots[0].jid == "robot0@localhost" and f.broker.jid == "broker@localhost"
    assert f.broker.task_log == demo.parent / "tasks.jsonl" and f.broker.retries == 2
    key = f.fleet_key()
    assert len(key) == 64 and key == (demo.parent / "fleet.key").read_bytes().strip()
    assert (
        fleet.read_secret(f.robots[1].password, f.base_dir)
        == (demo.parent / "robot1.password").read_bytes().strip()
    )
    assert (demo.parent / "fleet.key").stat().st_mode & 0o077 == 0
    with pytest.raises(AttributeError):
        f.tracker.rate_hz = 1.0  # frozen


def test_secrets_from_environment_and_missing(tmp_path: Path, monkeypatch):
    monkeypatch.setenv("MARLAX_TEST_FLEET_KEY", "k" * 20)
    assert fleet.read_secret({"env": "MARLAX_TEST_FLEET_KEY"}) == b"k" * 20
    monkeypatch.delenv("MARLAX_TEST_FLEET_KEY")
    with pytest.raises(MarlaxError, match="environment variable MARLAX_TEST_FLEET_KEY is not set"):
        fleet.read_secret({"env": "MARLAX_TEST_FLEET_KEY"})
    with pytest.raises(MarlaxError, match="cannot read"):
        fleet.read_secret({"file": "nope.key"}, tmp_path)
    (tmp_path / "short.key").write_text("short\n")
    raw = yaml.safe_load(fleet.write_demo_fleet(tmp_path / "f").read_text())
    raw["key"] = {"file": str(tmp_path / "short.key")}
    with pytest.raises(MarlaxError, match=r"^key: the fleet key must be at least 16 bytes, got 5$"):
        fleet.parse(raw, tmp_path).fleet_key()


def _set(raw: dict, path: str, value) -> None:
    """Set ``raw`` at the dotted ``path`` (``robots.1.index``); ``...`` deletes it."""
    *parents, last = path.split(".")
    node = raw
    for part in parents:
        node = node[int(part)] if isinstance(node, list) else node[part]
    if isinstance(node, list):
        node[int(last)] = value
    elif value is ...:
        del node[last]
    else:
        node[last] = value


BAD = [
    ("key", ..., r"^key: required$"),
    ("key", {"path": "x"}, r"^key: must be \{file: PATH\} or \{env: NAME\}"),
    ("colour", "blue", r"^colour: unknown key; allowed: key, arena, tracker"),
    (
        "tracker.rate",
        30,
        r"^tracker\.rate: unknown key; allowed: host, camera_port, rate_hz \(did you mean: rate_hz\?\)",
    ),
    ("tracker.rate_hz", 0, r"^tracker\.rate_hz: must be > 0 and <= 1000, got 0$"),
    ("tracker.rate_hz", "fast", r"^tracker\.rate_hz: must be a number, got 'fast'$"),
    ("tracker.camera_port", 70000, r"^tracker\.camera_port: must be an integer 1-65535, got 70000$"),
    ("tracker.host", "224.0.0.1", r"^tracker\.host: must be a unicast address, got 224\.0\.0\.1$"),
    ("tracker.host", "255.255.255.255", r"^tracker\.host: must be a unicast address"),
    ("arena.loss", 1.5, r"^arena\.loss: must be >= 0 and <= 1, got 1\.5$"),
    ("arena.speed_px_s", -1, r"^arena\.speed_px_s: must be > 0, got -1$"),
    ("arena.jitter_px", True, r"^arena\.jitter_px: must be a number, got True$"),
    ("arena", "yes", r"^arena: must be a mapping, got 'yes'$"),
    ("robots", [], r"^robots: must list exactly 2 robots \(the two-robot world\), got 0$"),
    ("robots.1.index", 0, r"^robots\[1\]\.index: 0 is already used by another robot$"),
    ("robots.1.index", 2, r"^robots\[1\]\.index: must be an integer 0-1, got 2$"),
    ("robots.0.name", "robot zero", r"^robots\[0\]\.name: must be 1-16 letters"),
    ("robots.0.driver", "wheels", r"^robots\[0\]\.driver: must be one of emulator, sphero, got 'wheels'$"),
    ("robots.0.driver", "sphero", r"^robots\[0\]\.sphero: required with driver: sphero"),
    ("robots.0.sphero", {"name": "SB-1"}, r"^robots\[0\]\.sphero: only allowed with driver: sphero$"),
    ("robots.0.tracker_port", ..., r"^robots\[0\]\.tracker_port: required \(an integer 1-65535\)$"),
    ("robots.0.speed", 3, r"^robots\[0\]\.speed: unknown key"),
    ("robots.0.password", "hunter2", r"^robots\[0\]\.password: must be \{file: PATH\} or \{env: NAME\}"),
    ("safety.stale_ms", -5, r"^safety\.stale_ms: must be > 0 and <= 60000, got -5$"),
    ("models", ["a"], r"^models: must be a mapping of model name to export directory"),
    ("models.outbound", 3, r"^models\.outbound: must be an export directory \(a string\), got 3$"),
    ("xmpp.port", "5222", r"^xmpp\.port: must be an integer 1-65535, got '5222'$"),
    ("broker.jid", "broker", r"^broker\.jid: must be an XMPP address user@domain, got 'broker'$"),
    ("broker.retries", 1.5, r"^broker\.retries: must be an integer 0-100, got 1\.5$"),
]


@pytest.mark.parametrize(("path", "value", "message"), BAD, ids=[f"{p}={v!r}" for p, v, _ in BAD])
def test_bad_entry_is_one_line_error_naming_the_key_path(demo: Path, path, value, message):
    raw = yaml.safe_load(demo.read_text())
    bad = copy.deepcopy(raw)
    _set(bad, path, value)
    demo.write_text(yaml.safe_dump(bad))
    with pytest.raises(MarlaxError) as info:
        fleet.load(demo)
    text = str(info.value)
    assert "\n" not in text
    assert text.startswith("fleet.yaml: ")
    assert __import__("re").search(message, text.removeprefix("fleet.yaml: ")), text


def test_shared_port_and_unknown_robot_and_bad_yaml(demo: Path):
    raw = yaml.safe_load(demo.read_text())
    raw["robots"][1]["tracker_port"] = raw["tracker"]["camera_port"]
    with pytest.raises(
        MarlaxError, match=r"^robots\[1\]\.tracker_port: 127\.0\.0\.1:\d+ is already used by tracker"
    ):
        fleet.parse(raw, demo.parent)
    f = fleet.load(demo)
    with pytest.raises(MarlaxError, match=r"no robot 'robot2'; the robots are robot0, robot1 \(did you mean"):
        f.robot("robot2")
    with pytest.raises(
        MarlaxError, match=r"no model 'outbond'; models are outbound, return \(did you mean: outbound"
    ):
        f.model("outbond")
    demo.write_text("key: {file: fleet.key\nrobots: [")
    with pytest.raises(MarlaxError, match=r"^fleet file .*fleet\.yaml: not valid YAML at line \d+$"):
        fleet.load(demo)


def test_a_part_given_a_bad_fleet_file_prints_one_line_and_exits_2(demo: Path):
    raw = yaml.safe_load(demo.read_text())
    raw["tracker"]["rate_hz"] = -1
    demo.write_text(yaml.safe_dump(raw))
    for part in ("tracker", "arena"):
        done = subprocess.run(
            [sys.executable, "-m", f"marlax.deploy.{part}", "--config", str(demo)],
            capture_output=True,
            text=True,
            timeout=60,
            cwd=ROOT,
        )
        assert done.returncode == 2, done.stderr
        assert done.stderr == "error: fleet.yaml: tracker.rate_hz: must be > 0 and <= 1000, got -1\n"


def test_free_ports_are_distinct_across_socket_kinds_and_avoid_the_given_ones():
    import socket

    taken = fleet.free_port()
    ports = fleet.free_ports([socket.SOCK_DGRAM] * 4 + [socket.SOCK_STREAM] * 4, avoid=[taken])
    assert len(set(ports)) == 8 and taken not in ports
