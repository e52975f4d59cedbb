"""Tracker, arena, drivers, safety and the robot loop, as separate processes over UDP on loopback."""

from __future__ import annotations

import json
import math
import os
import select
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from marlax.deploy import arena, driver, fleet, protocol, robot_loop, safety, service
from marlax.errors import MarlaxError
from tests.deploy.udp_processes import ROOT, GreedyStub, Parts, RecordingDriver, read_log, wait_until

TARGETS = [[200.0, 200.0], [300.0, 200.0]]  # base_goal_continuous-v0's landmarks


@pytest.fixture
def parts():
    owned = Parts()
    try:
        yield owned
    finally:
        owned.end_all()


@pytest.fixture
def loops():
    """Robot loops and drivers a test opens, closed whatever happens."""
    opened: list = []
    try:
        yield opened
    finally:
        for thing in reversed(opened):
            thing.close()


def _fleet(tmp_path: Path, **sections) -> tuple[Path, fleet.Fleet]:
    path = fleet.write_demo_fleet(tmp_path, **sections)
    return path, fleet.load(path)


def _positions_datagram(key: bytes, seq: int, positions, stamp: float, sender: str = "tracker") -> bytes:
    robots = tuple(
        protocol.RobotPosition(i, float(x), float(y), None, stamp) for i, (x, y) in enumerate(positions)
    )
    return protocol.encode(protocol.Positions(robots), key, sender, seq, stamp)


def test_stale_or_missing_positions_hold():
    now = 1000.0
    assert safety.is_stale(None, now, 0.2)
    assert safety.is_stale(np.array([now, np.nan]), now, 0.2)  # one robot never seen
    assert safety.is_stale(np.array([now, now - 0.21]), now, 0.2)
    assert not safety.is_stale(np.array([now - 0.19, now]), now, 0.2)
    pos = np.array([[100.0, 100.0], [300.0, 300.0]])
    move = np.array([10.0, 0.0])
    assert safety.check(pos, np.array([now - 0.3, now]), now, 0, move, 10.0, 0.2) == safety.STALE
    assert safety.check(None, None, now, 0, move, 10.0, 0.2) == safety.STALE
    assert safety.check(pos, np.array([now, now]), now, 0, move, 10.0, 0.2) is None


def test_a_move_towards_the_other_robot_holds_and_a_move_away_does_not():
    now, stamps = 1000.0, np.array([1000.0, 1000.0])
    pos = np.array([[100.0, 100.0], [100.0, 118.0]])  # 18 px apart, radius 10
    up, down, right = np.array([0.0, 10.0]), np.array([0.0, -10.0]), np.array([10.0, 0.0])
    assert safety.check(pos, stamps, now, 0, up, 10.0, 0.2) == safety.COLLISION_COURSE  # would end 8 px apart
    assert safety.check(pos, stamps, now, 1, -up, 10.0, 0.2) == safety.COLLISION_COURSE  # robot 1 moving down
    assert safety.check(pos, stamps, now, 0, down, 10.0, 0.2) is None
    assert safety.check(pos, stamps, now, 0, right, 10.0, 0.2) is None  # ends 20.6 px away
    # With the other robot's possible move as a margin, ending 15 px apart is too close.
    apart = np.array([[100.0, 100.0], [100.0, 125.0]])
    assert safety.check(apart, stamps, now, 0, up, 10.0, 0.2) is None
    assert safety.check(apart, stamps, now, 0, up, 10.0, 0.2, margin_px=10.0) == safety.COLLISION_COURSE
    # A move that passes through the other robot holds though it ends far away (the path counts).
    through = np.array([[100.0, 100.0], [100.0, 120.0]])
    assert safety.check(through, stamps, now, 0, np.array([0.0, 40.0]), 10.0, 0.2) == safety.COLLISION_COURSE
    # Already too close: a move that never comes closer is allowed (it can only help), others hold.
    close = np.array([[100.0, 100.0], [100.0, 105.0]])
    assert safety.check(close, stamps, now, 0, down, 10.0, 0.2) is None
    assert safety.check(close, stamps, now, 0, right, 10.0, 0.2) is None
    assert safety.check(close, stamps, now, 0, up, 10.0, 0.2) == safety.COLLISION_COURSE
    assert safety.check(close, stamps, now, 0, np.array([7.0, 7.0]), 10.0, 0.2) == safety.COLLISION_COURSE
    assert safety.closest_approach(np.zeros(2), np.array([10.0, 0.0]), np.array([5.0, 3.0])) == 3.0


def test_decide_holds_moves_and_finishes(tmp_path: Path, loops):
    _, f = _fleet(tmp_path)
    loop = robot_loop.RobotLoop(f, "robot1", {"outbound": GreedyStub(TARGETS)}, RecordingDriver())
    loops.append(loop)
    now = 1000.0
    fresh = np.array([now - 0.05, now - 0.01])

    def fix(positions, stamps=fresh):
        return robot_loop.Fix(np.asarray(positions, np.float64), np.asarray(stamps), 0.0)

    assert loop.decide("outbound", None, now) == robot_loop.Command("hold", reason="stale")
    old = np.array([now - 0.3, now])
    assert loop.decide("outbound", fix([[100, 100], [100, 300]], old), now).reason == "stale"
    move = loop.decide("outbound", fix([[100, 100], [100, 300]]), now)
    assert (move.kind, move.heading, move.step_px, move.action) == ("move", (1.0, 0.0), 10.0, 3)
    done = loop.decide("outbound", fix([[100, 100], [297.0, 202.0]]), now)
    assert done.kind == "done"
    # Robot 0 sits on robot 1's path: the greedy move right holds.
    blocked = loop.decide("outbound", fix([[125, 300], [100, 300]]), now)
    assert (blocked.kind, blocked.reason, blocked.action) == ("hold", "collision_course", 3)
    with pytest.raises(MarlaxError, match=r"robot robot1: no model 'return'; loaded: outbound"):
        loop.decide("return", None, now)


def test_sphero_heading_and_speed_conversion():
    assert driver.sphero_roll((0.0, 1.0), 10.0, 200.0, 60) == (0, 60, 0.05)  # up: the aim
    assert driver.sphero_roll((1.0, 0.0), 20.0, 200.0, 60) == (90, 60, 0.1)  # right: clockwise 90
    assert driver.sphero_roll((0.0, -1.0), 10.0, 100.0, 80)[0] == 180
    assert driver.sphero_roll((-1.0, 0.0), 10.0, 100.0, 80)[0] == 270
    assert driver.sphero_roll((-math.sqrt(0.5), math.sqrt(0.5)), 10.0, 100.0, 80)[0] == 315
    with pytest.raises(ValueError):
        driver.sphero_roll((0.0, 0.0), 10.0, 100.0, 80)
    with pytest.raises(ValueError):
        driver.sphero_roll((0.0, 1.0), 10.0, 100.0, 300)


BLOCK = """
import importlib.abc, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {blocked!r}:
            raise ImportError(f"blocked: {{name}}")
sys.meta_path.insert(0, Block())
"""


def _run_blocked(code: str, blocked: set[str]) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", BLOCK.format(blocked=blocked) + code],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )


def test_the_robot_side_runs_where_jax_cannot_be_imported(tmp_path: Path):
    path, _ = _fleet(tmp_path)
    code = f"""
from marlax.deploy import arena, fleet, protocol, safety, driver, robot_loop, tracker, service
f = fleet.load({str(path)!r})
d = driver.EmulatorDriver(f, "robot0")
d.move((0.0, 1.0), 10.0)
d.close()
print("ok", sorted(m for m in sys.modules if m.split(".")[0] in ("jax", "flax", "jaxlib")))
"""
    done = _run_blocked(code, {"jax", "flax", "jaxlib", "optax"})
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ok []"


def test_the_sphero_driver_without_its_extra_is_a_one_line_error(tmp_path: Path):
    raw = yaml.safe_load(fleet.write_demo_fleet(tmp_path).read_text())
    raw["robots"][0]["driver"] = "sphero"
    raw["robots"][0]["sphero"] = {"name": "SB-1234"}
    (tmp_path / "fleet.yaml").write_text(yaml.safe_dump(raw))
    code = f"""
from marlax.deploy import driver, fleet
from marlax.errors import MarlaxError
try:
    driver.make(fleet.load({str(tmp_path / "fleet.yaml")!r}), "robot0")
except MarlaxError as error:
    print(error)
"""
    done = _run_blocked(code, {"spherov2"})
    assert done.returncode == 0, done.stderr
    assert done.stdout == "driver sphero needs the spherov2 package: pip install 'marlax[sphero]'\n"


def _run_loop(loop: robot_loop.RobotLoop, model: str, deadline_s: float, stop: threading.Event | None = None):
    result: dict = {}
    thread = threading.Thread(
        target=lambda: result.update(
            outcome=loop.execute(model, deadline_s, (stop or threading.Event()).is_set)
        ),
        daemon=True,
    )
    thread.start()
    return thread, result


def test_two_robots_reach_their_targets_through_arena_and_tracker_processes(tmp_path: Path, parts, loops):
    path, f = _fleet(tmp_path)
    parts.start("arena", path)
    parts.start("tracker", path)
    stub = GreedyStub(TARGETS)
    threads = []
    for name in ("robot0", "robot1"):
        emulator = driver.EmulatorDriver(f, name)
        loops.append(emulator)
        loop = robot_loop.RobotLoop(f, name, {"outbound": stub}, emulator)
        loops.append(loop)
        threads.append((loop, *_run_loop(loop, "outbound", 20.0)))
    for _, thread, _ in threads:
        thread.join(25.0)
    times = []
    for loop, _, result in threads:
        outcome = result["outcome"]
        assert outcome.status == "done", outcome
        assert outcome.distance_px < stub.success_radius
        assert outcome.holds.get("collision_course", 0) == 0
        assert all(n == 0 for n in loop.dropped.values()), loop.dropped
        times += outcome.decision_s
    assert [part.end() for part in parts.parts] == [0, 0]  # SIGTERM: an orderly stop
    log = read_log(f.arena.trajectory_log)
    assert not [r for r in log if r["event"] == "collision"]
    truth = np.array([r["pos"] for r in log if r["event"] == "truth"][-1])
    # The true end positions are near the targets (sensing jitter and the last move's noise aside).
    assert np.all(np.linalg.norm(truth - np.array(TARGETS), axis=1) < stub.success_radius + 5.0), truth
    ms = np.array(times) * 1e3
    figures = {"n": len(ms), "median_ms": float(np.median(ms)), "p99_ms": float(np.percentile(ms, 99))}
    print("decision time through the processes", json.dumps(figures))
    assert len(ms) >= 30, figures  # the time itself is measured by the deployment demo, not asserted


def test_decision_time_datagram_in_to_command_out(tmp_path: Path, loops):
    """The robot's path alone: positions datagram read from its socket -> decide -> motion datagram sent."""
    _, f = _fleet(tmp_path)
    emulator = driver.EmulatorDriver(f, "robot0")
    loops.append(emulator)
    loop = robot_loop.RobotLoop(f, "robot0", {"outbound": GreedyStub(TARGETS)}, emulator)
    loops.append(loop)
    key, robot = f.fleet_key(), f.robot("robot0")
    sink = service.bind_udp(f.arena.host, f.arena.command_port, "arena")  # stands in for the arena
    out = service.send_socket()
    try:
        times, seq, got = [], 1, 0
        for _ in range(2000):
            seq += 1
            out.sendto(
                _positions_datagram(key, seq, [[100, 100], [100, 300]], time.time()),
                (robot.host, robot.tracker_port),
            )
            select.select([loop.sock], [], [], 1.0)
            data = loop.sock.recv(65535)
            received = time.perf_counter()
            loop.absorb(data, received)
            command = loop.decide("outbound", loop.fix(), time.time())
            emulator.move(command.heading, command.step_px)
            times.append(time.perf_counter() - received)
            assert command.kind == "move"
            got += sum(1 for _ in service.drain(sink))
    finally:
        sink.close()
        out.close()
    assert got == emulator.sent == 2000  # every command really went out
    ms = np.array(times) * 1e3
    figures = {"n": len(ms), "median_ms": float(np.median(ms)), "p99_ms": float(np.percentile(ms, 99))}
    print("decision time, datagram in -> command out", json.dumps(figures))
    assert len(ms) == 2000, figures  # the time itself is measured by the deployment demo, not asserted


ATTACKER = """
import os, random, socket, sys, time
from marlax.deploy import protocol
noise = random.Random(7)  # the same garbage every run
port, recorded = int(sys.argv[1]), [bytes.fromhex(h) for h in sys.argv[2].split(",")]
sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
forger = protocol.Sender(os.urandom(32), "tracker")  # the format, but not the fleet key
def fresh():
    now = time.time()
    robots = tuple(protocol.RobotPosition(i, 100.0, 100.0 + 200 * i, None, now) for i in range(2))
    return protocol.Positions(robots)
for _ in range(20):
    sock.sendto(forger.pack(fresh()), ("127.0.0.1", port))          # forged
    sock.sendto(noise.randbytes(64 + _ * 7), ("127.0.0.1", port))       # garbage
    sock.sendto(noise.randbytes(20), ("127.0.0.1", port))                # truncated garbage
    for data in recorded:                                           # replays and old recordings
        sock.sendto(data, ("127.0.0.1", port))
        sock.sendto(data[: len(data) // 2], ("127.0.0.1", port))    # truncated copies
    time.sleep(0.01)
sock.close()
"""


def test_forged_garbage_truncated_replayed_and_old_datagrams_issue_no_command(tmp_path: Path, loops):
    # A long stale age, so only what the loop accepts during the attack could make it move.
    _, f = _fleet(tmp_path, safety={"stale_ms": 5000.0})
    recorder = RecordingDriver()
    loop = robot_loop.RobotLoop(f, "robot0", {"outbound": GreedyStub(TARGETS)}, recorder)
    loops.append(loop)
    key, robot = f.fleet_key(), f.robot("robot0")
    now = time.time()
    start = [[100.0, 100.0], [100.0, 300.0]]
    genuine = _positions_datagram(key, 10, start, now)
    assert loop.absorb(genuine) and loop.receiver.accepted == 1
    stop = threading.Event()
    thread, result = _run_loop(loop, "outbound", 30.0, stop)
    try:
        time.sleep(0.3)
        assert recorder.calls == []  # nothing new arrived since execute began: no decision
        # What an attacker may have recorded: the genuine datagram (a replay) and a genuine one from
        # two seconds ago with a fresh position inside (out of the window).
        then = time.time() - 2.0
        old = protocol.encode(
            protocol.Positions(
                tuple(protocol.RobotPosition(i, 50.0, 50.0, None, time.time()) for i in range(2))
            ),
            key,
            "tracker",
            11,
            then,
        )
        attack = subprocess.run(
            [sys.executable, "-c", ATTACKER, str(robot.tracker_port), f"{genuine.hex()},{old.hex()}"],
            capture_output=True,
            text=True,
            timeout=60,
            cwd=ROOT,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
        )
        assert attack.returncode == 0, attack.stderr
        assert wait_until(lambda: sum(loop.dropped.values()) >= 140, 5.0)
        time.sleep(0.3)
        assert recorder.calls == [], recorder.calls  # no move, not even a stop: nothing was acted on
        dropped = dict(loop.dropped)
        assert dropped["unauthenticated"] >= 20 - 2  # loopback may drop a few datagrams under load
        assert dropped["replayed"] >= 18 and dropped["out_of_window"] >= 18
        assert dropped["truncated"] >= 3 * 18
        assert sum(dropped.values()) <= 120 + 20 and loop.receiver.accepted == 1
        # The loop was able to move all along: one genuine new datagram, and it does.
        out = service.send_socket()
        try:
            out.sendto(_positions_datagram(key, 12, start, time.time()), (robot.host, robot.tracker_port))
        finally:
            out.close()
        assert wait_until(lambda: recorder.count("move") == 1, 2.0)
        print("dropped during the attack", json.dumps(dropped))
    finally:
        stop.set()
        thread.join(5.0)
    assert result["outcome"].reason == "stopped"


def test_the_tracker_stopping_stops_the_robot_within_the_stale_age_plus_one_control_period(
    tmp_path: Path, parts, loops
):
    path, f = _fleet(tmp_path)
    parts.start("arena", path)
    tracker = parts.start("tracker", path)
    emulator = driver.EmulatorDriver(f, "robot0")
    loops.append(emulator)
    recorder = RecordingDriver(emulator)
    far = [[390.0, 100.0], [300.0, 200.0]]  # robot 0 heads right along y = 100 for seconds
    loop = robot_loop.RobotLoop(f, "robot0", {"outbound": GreedyStub(far)}, recorder)
    loops.append(loop)
    stop = threading.Event()
    thread, result = _run_loop(loop, "outbound", 20.0, stop)
    try:
        assert wait_until(lambda: recorder.count("move") >= 5, 5.0), recorder.calls
        tracker.end(signal.SIGKILL)
        killed = time.monotonic()
        bound = f.safety.stale_s + f.safety.control_period_s
        assert wait_until(lambda: recorder.first_after("stop", killed) is not None, bound + 1.0)
        stopped = recorder.first_after("stop", killed)[1]
        # Stopped, and holding: no move after it.
        time.sleep(0.5)
        assert recorder.first_after("move", stopped) is None
        assert loop.holds["stale"] >= 1
        # The last positions datagram the robot took, on the same clock as the driver's calls.
        last = loop.fix().received - time.perf_counter() + time.monotonic()
        figures = {
            "kill_to_stop_s": stopped - killed,
            "last_datagram_to_stop_s": stopped - last,
            "bound_s": bound,
        }
        print("tracker killed -> driver stop", json.dumps(figures))
        assert stopped - killed <= bound, (stopped - killed, bound)
    finally:
        stop.set()
        thread.join(5.0)
    assert result["outcome"].status == "failure"
    # The arena got the stop: the true position no longer changes once the stop has arrived.
    time.sleep(0.2)
    parts.end_all()
    log = read_log(f.arena.trajectory_log)
    truth = [(r["t"], r["pos"][0]) for r in log if r["event"] == "truth"]
    wall_stop = time.time() - (time.monotonic() - stopped)
    after = np.array([p for t, p in truth if t > wall_stop + 0.1])
    assert len(after) > 5 and np.ptp(after, axis=0).max() < 1e-9, after


def test_the_arena_executes_moves_with_noise_senses_with_jitter_latency_and_loss_and_logs_collisions(
    tmp_path: Path, parts, loops
):
    settings = {"actuation_noise_px": 2.0, "jitter_px": 1.0, "latency_ms": 40.0, "loss": 0.25, "seed": 3}
    path, f = _fleet(tmp_path, arena=settings, tracker={"rate_hz": 100.0})
    # The test is the tracker: it reads the camera frames on the tracker's port.
    camera = service.bind_udp(f.tracker.host, f.tracker.camera_port, "tracker")
    key = f.fleet_key()
    receiver = protocol.Receiver(key, kinds=(protocol.CAMERA_FRAME,))
    frames: list[tuple[float, protocol.CameraFrame]] = []

    def read_frames(seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            select.select([camera], [], [], left)
            for data, _ in service.drain(camera):
                envelope = receiver.receive(data)
                if envelope is not None:
                    frames.append((time.time(), envelope.message))

    try:
        parts.start("arena", path)
        emulator = driver.EmulatorDriver(f, "robot0")
        loops.append(emulator)
        steps = []
        for i in range(30):
            arena.reset(f, i + 1, np.array([[100.0, 100.0], [300.0, 300.0]]))
            emulator.move((1.0, 0.0), 10.0)  # 10 px take 50 ms at 200 px/s
            read_frames(0.12)
            steps.append(i + 1)
        # A collision: robot 0 driven into robot 1.
        arena.reset(f, 100, np.array([[100.0, 100.0], [100.0, 130.0]]))
        emulator.move((0.0, 1.0), 30.0)
        read_frames(0.4)
        # Robot 1 passing robot 0 at 15 px is no collision.
        arena.reset(f, 101, np.array([[100.0, 100.0], [85.0, 50.0]]))
        robot1 = driver.EmulatorDriver(f, "robot1")
        loops.append(robot1)
        robot1.move((0.0, 1.0), 100.0)
        read_frames(0.7)
        assert not (emulator.sock.fileno() < 0)
    finally:
        camera.close()
        parts.end_all()
    log = read_log(f.arena.trajectory_log)
    # Actuation noise: each 10 px move ends 10 px right of the reset point, give or take 2 px per axis.
    ends = {}
    for record in log:
        if record["event"] == "truth" and record["episode"] in steps:
            ends[record["episode"]] = record["pos"][0]
    error = np.array([ends[e] for e in steps]) - np.array([110.0, 100.0])  # [30, 2]
    assert np.all(np.abs(error.mean(axis=0)) < 1.5), error.mean(axis=0)
    assert 1.0 < error.std() < 3.2, error.std()
    assert np.abs(error).max() > 0.5  # really noisy, not exact
    # Sensing jitter: frames against the truth logged at the same capture instant.
    truth = {r["t"]: np.array(r["pos"]) for r in log if r["event"] == "truth"}
    seen = [
        (np.array([[r.x, r.y] for r in fr.robots]) - truth[fr.stamp]) for _, fr in frames if fr.stamp in truth
    ]
    jitter = np.concatenate(seen).ravel()
    assert len(seen) > 100 and 0.8 < jitter.std() < 1.2 and abs(jitter.mean()) < 0.15, (
        len(seen),
        jitter.std(),
    )
    # Latency: a frame reaches the tracker about 40 ms after its capture.
    delays = np.array([arrived - fr.stamp for arrived, fr in frames])
    assert np.median(delays) > 0.038, np.median(delays)  # never earlier than the latency
    assert np.median(delays) < 0.25, np.median(delays)  # and not lost in a queue (loose: a loaded CPU)
    # Loss: about a quarter of the frames never left.
    stop_record = next(r for r in log if r["event"] == "stop")
    lost = stop_record["frames_lost"] / (stop_record["frames_lost"] + stop_record["frames_sent"])
    assert 0.15 < lost < 0.35 and stop_record["frames_sent"] > 200, stop_record
    assert len(frames) >= 0.9 * stop_record["frames_sent"] - 10
    # Collisions: exactly one contact, in episode 100, on the true positions.
    collisions = [r for r in log if r["event"] == "collision"]
    assert [c["episode"] for c in collisions] == [100], collisions
    assert collisions[0]["distance"] < 10.0 and stop_record["collisions"] == 1
    assert stop_record["commands"] == 32 and sum(stop_record["dropped"].values()) == 0
