"""The private Prosody, certificate checks, joining a server, and the request -> agree latency."""

from __future__ import annotations

import statistics
import subprocess
import time

import pytest

from marlax.deploy import xmpp
from marlax.errors import MarlaxError
from tests.deploy.agent_processes import STUB, Procs, edit_fleet, make_fleet, read_jsonl, server_for


def listening(pid: int) -> list[str]:
    """The local addresses TCP sockets of process ``pid`` listen on."""
    out = subprocess.run(["ss", "-Hltnp"], capture_output=True, text=True, timeout=10).stdout
    return [line.split()[3] for line in out.splitlines() if f"pid={pid}," in line]


def test_server_listens_on_loopback_only_and_stops_in_bounded_time(prosody_installed, tmp_path):
    with xmpp.ProsodyServer(accounts={"a": "a-password"}) as server:
        assert listening(server.proc.pid) == [f"127.0.0.1:{server.port}"]  # c2s only: no s2s, no HTTP
        config = server.config_file.read_text()
        assert 'modules_disabled = { "s2s", "s2s_auth_certs" }' in config and "http_ports = { }" in config
        proc = server.proc
        server.restart()
        assert proc.poll() is not None and server.proc.poll() is None
        assert xmpp.wait_accepts(server.host, server.port, 1.0)
        start = time.monotonic()
        server.stop()
        assert time.monotonic() - start < server.stop_timeout_s + 1
        assert not xmpp.wait_accepts("127.0.0.1", server.port, 0.2)


def test_join_and_address_errors(prosody_installed):
    with xmpp.ProsodyServer() as server:
        assert xmpp.join(server.host, server.port).port == server.port
        port = server.port
    with pytest.raises(MarlaxError, match="no XMPP server accepts connections"):
        xmpp.join("127.0.0.1", port, timeout_s=0.3)
    assert xmpp.parse_address("127.0.0.1:5222") == ("127.0.0.1", 5222)
    for bad in ("localhost", "h:0", "h:99999", ":5222", "h:x"):
        with pytest.raises(MarlaxError, match="HOST:PORT"):
            xmpp.parse_address(bad)


def test_agents_verify_the_server_certificate_against_the_ca_file(prosody_installed, tmp_path):
    config = make_fleet(tmp_path / "fleet")
    server = server_for(config)
    procs = Procs(tmp_path)
    try:
        good = edit_fleet(config, config.parent / "good.yaml", xmpp={"ca_file": str(server.ca_file)})
        procs.robot(good, "robot0")
        procs.broker(good, "--episodes", "1")
        # robot1 is absent: its tasks fail, robot0's go through with the certificate verified.
        other, _, _ = xmpp.write_certificates(tmp_path, "localhost")  # a CA that did not sign the server's
        bad = edit_fleet(config, config.parent / "bad.yaml", xmpp={"ca_file": str(other)})
        stub = [str(STUB), "--calls", str(tmp_path / "robot1.calls")]
        procs.start("robot1", [*stub, "--config", str(bad), "--name", "robot1"])
        assert procs.wait_exit("robot1", 40) == 2
        assert "could not log in" in procs.output("robot1")
        assert procs.wait_exit("broker", 60) == 0, procs.output("broker")
        statuses = {
            r["task_id"]: r["status"]
            for r in read_jsonl(config.parent / "tasks.jsonl")
            if r["kind"] == "outcome"
        }
        assert statuses == {
            "e0000-outbound-robot0": "done",
            "e0000-return-robot0": "done",
            "e0000-outbound-robot1": "failed",
            "e0000-return-robot1": "failed",
        }
    finally:
        procs.end_all()
        server.close()


def test_request_agree_latency_over_prosody(prosody_installed, tmp_path):
    """Measures the broker's request -> agree round trip (two processes, TLS, Prosody); prints it."""
    config = make_fleet(tmp_path / "fleet", stay_s=0.0)
    server = server_for(config)
    procs = Procs(tmp_path)
    try:
        procs.robot(config, "robot0", duration=0.0)
        procs.robot(config, "robot1", duration=0.0)
        procs.broker(config, "--episodes", "10")
        assert procs.wait_exit("broker", 90) == 0, procs.output("broker")
    finally:
        procs.end_all()
        server.close()
    records = read_jsonl(config.parent / "tasks.jsonl")
    rtts = sorted(r["rtt_ms"] for r in records if r.get("performative") == "agree")
    assert len(rtts) == 40
    median, p90 = statistics.median(rtts), rtts[int(0.9 * len(rtts))]
    print(f"request -> agree over Prosody: median {median:.2f} ms, p90 {p90:.2f} ms, max {rtts[-1]:.2f} ms")
    assert rtts[0] > 0.0  # every agree was timed; the demo's result reports the figures
