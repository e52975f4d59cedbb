"""The emulated arena: the robots' true positions, their motors and the ceiling camera, as one process.

Model (all options in the fleet file's ``arena`` section):

* Robots start at the world's bases (:data:`BASES`) with Gaussian jitter of
  ``actuation_noise_px``; an :class:`~marlax.deploy.protocol.ArenaReset` puts
  them anywhere between episodes (answered with an ``ArenaAck``).
* A :class:`~marlax.deploy.protocol.Motion` for robot ``i`` replaces what it is
  doing with a straight move of ``step_px`` along the heading plus Gaussian
  noise of ``actuation_noise_px`` on each axis (the world's ``move_noise``),
  executed at ``speed_px_s``; a stop ends the move. Motion is integrated at
  :data:`INTEGRATION_HZ`; the walls stop a robot at ``[0, size]``.
* A collision is two robots closer than the collision radius on their true
  positions at any integration step; each contact is one event.
* The camera captures every robot at the tracker's ``rate_hz`` with Gaussian
  jitter ``jitter_px``; a frame is lost with probability ``loss`` and reaches
  the tracker ``latency_ms`` after capture.
* ``trajectory_log`` gets one JSON object per line (flushed and fsynced):
  ``{"event": "truth", "t", "episode", "pos": [[x, y], ...]}`` at every camera
  tick, ``{"event": "reset", ...}`` and ``{"event": "collision", "t",
  "episode", "distance", "pos"}``.

The arena stands in for hardware, so it is not run on the robots.
"""

from __future__ import annotations

import contextlib
import heapq
import json
import math
import os
import select
import socket
import threading
import time
from pathlib import Path

import numpy as np

from marlax.deploy import protocol, service
from marlax.deploy.fleet import ArenaConfig, Fleet
from marlax.errors import MarlaxError

INTEGRATION_HZ = 200.0
BASES = ((100.0, 100.0), (100.0, 300.0))  # base_goal_continuous-v0's default bases (px)
COLLISION_RADIUS = 10.0  # base_goal_continuous-v0's default (px)


class ArenaModel:
    """The arena's physics without sockets: true positions ``[N, 2]``, moves, collisions.

    ``rng`` draws the actuation noise, the start jitter, the camera's jitter and its losses.
    """

    def __init__(
        self,
        config: ArenaConfig,
        starts: np.ndarray,
        collision_radius: float = COLLISION_RADIUS,
        rng: np.random.Generator | None = None,
    ):
        self.config, self.collision_radius = config, float(collision_radius)
        self.rng = rng if rng is not None else np.random.default_rng(config.seed)
        self.episode = 0
        self.collisions = 0
        self.pos = np.zeros((len(starts), 2))
        self.remaining = np.zeros_like(self.pos)  # [N, 2] displacement still to travel
        self.heading = np.full(len(starts), np.nan)  # [N] radians of the last move, NaN before one
        self.in_contact = False
        start = np.asarray(starts, np.float64)
        self.place(start + config.actuation_noise_px * self.rng.normal(size=start.shape), 0)

    def place(self, positions: np.ndarray, episode: int) -> None:
        """Put the robots at ``positions`` ``[N, 2]``, still, for ``episode``."""
        self.pos = np.clip(np.asarray(positions, np.float64), 0.0, self.config.size)
        self.remaining[:] = 0.0
        self.heading[:] = np.nan
        self.episode = episode
        self.in_contact = self.distance() < self.collision_radius

    def command(self, motion: protocol.Motion) -> bool:
        """Start ``motion``; ``False`` for a robot index the arena does not have."""
        i = motion.index
        if i >= len(self.pos):
            return False
        if motion.heading is None or motion.step_px == 0.0:
            self.remaining[i] = 0.0
            return True
        move = np.asarray(motion.heading) * motion.step_px
        move = move + self.config.actuation_noise_px * self.rng.normal(size=2)
        self.remaining[i] = move
        self.heading[i] = math.atan2(move[1], move[0])
        return True

    def distance(self) -> float:
        return float(np.linalg.norm(self.pos[0] - self.pos[1]))

    def advance(self, dt: float) -> bool:
        """Integrate ``dt`` seconds of motion; ``True`` when a new contact (a collision) began."""
        travel = self.config.speed_px_s * dt
        left = np.linalg.norm(self.remaining, axis=1, keepdims=True)  # [N, 1]
        fraction = np.where(left > travel, travel / np.maximum(left, 1e-12), 1.0)
        step = self.remaining * fraction
        target = self.pos + step
        clipped = np.clip(target, 0.0, self.config.size)
        self.remaining = np.where(clipped != target, 0.0, self.remaining - step)  # a wall ends the move
        self.pos = clipped
        touching = self.distance() < self.collision_radius
        began = touching and not self.in_contact
        self.in_contact = touching
        self.collisions += int(began)
        return began

    def capture(self, now: float) -> protocol.CameraFrame | None:
        """A camera frame at ``now`` with sensing jitter, or ``None`` when it is lost."""
        if self.config.loss > 0 and self.rng.random() < self.config.loss:
            return None
        seen = self.pos + self.config.jitter_px * self.rng.normal(size=self.pos.shape)
        robots = tuple(
            protocol.RobotPosition(
                index=i,
                x=float(x),
                y=float(y),
                heading=None if math.isnan(self.heading[i]) else float(self.heading[i]),
                stamp=now,
            )
            for i, (x, y) in enumerate(seen)
        )
        return protocol.CameraFrame(stamp=now, robots=robots)


class _Log:
    """An append-only JSON-lines file, each line flushed and fsynced."""

    def __init__(self, path: Path):
        path.parent.mkdir(parents=True, exist_ok=True)
        self.handle = open(path, "a", encoding="utf-8")  # noqa: SIM115 (closed by close())

    def write(self, record: dict) -> None:
        self.handle.write(json.dumps(record, separators=(",", ":")) + "\n")
        self.handle.flush()
        os.fsync(self.handle.fileno())

    def close(self) -> None:
        self.handle.close()


def run(
    fleet: Fleet,
    name: str | None = None,
    stop_event: threading.Event | None = None,
    collision_radius: float = COLLISION_RADIUS,
) -> None:
    """Run the emulated arena of ``fleet`` until ``stop_event`` is set (``name`` is unused: one arena)."""
    del name
    if fleet.arena is None:
        raise MarlaxError("arena: the fleet file has no arena section (a real fleet has no emulator)")
    config, stop_event = fleet.arena, stop_event or threading.Event()
    key = fleet.fleet_key()
    receiver = protocol.Receiver(key, kinds=(protocol.MOTION, protocol.ARENA_RESET))
    sender = protocol.Sender(key, "arena")
    model = ArenaModel(config, np.asarray(BASES), collision_radius)
    tracker_address = (fleet.tracker.host, fleet.tracker.camera_port)
    commands = service.bind_udp(config.host, config.command_port, "arena.command_port")
    camera = service.send_socket()
    log = _Log(config.trajectory_log)
    in_flight: list[tuple[float, int, protocol.CameraFrame]] = []  # (due time, order, frame), a heap
    counts = {"commands": 0, "frames_sent": 0, "frames_lost": 0}
    try:
        log.write({"event": "start", "t": time.time(), "episode": 0, "pos": model.pos.tolist()})
        print(
            f"arena: commands on {config.host}:{config.command_port}, frames to "
            f"{tracker_address[0]}:{tracker_address[1]}",
            flush=True,
        )
        dt, frame_period = 1.0 / INTEGRATION_HZ, 1.0 / fleet.tracker.rate_hz
        next_step = next_frame = time.monotonic()
        while not stop_event.is_set():
            wait = min(next_step, next_frame, in_flight[0][0] if in_flight else math.inf) - time.monotonic()
            if wait > 0:
                select.select([commands], [], [], wait)
            for data, address in service.drain(commands):
                envelope = receiver.receive(data)
                if envelope is None:
                    continue
                message = envelope.message
                if isinstance(message, protocol.Motion):
                    counts["commands"] += model.command(message)
                elif len(message.positions) == len(model.pos):
                    model.place(np.asarray(message.positions), message.episode)
                    log.write(
                        {
                            "event": "reset",
                            "t": time.time(),
                            "episode": model.episode,
                            "pos": model.pos.tolist(),
                        }
                    )
                    _send(commands, sender.pack(protocol.ArenaAck(model.episode)), address)
            now = time.monotonic()
            while next_step <= now:
                if model.advance(dt):
                    log.write(
                        {
                            "event": "collision",
                            "t": time.time(),
                            "episode": model.episode,
                            "distance": model.distance(),
                            "pos": model.pos.tolist(),
                        }
                    )
                next_step += dt
            if next_frame <= now:
                wall = time.time()
                log.write({"event": "truth", "t": wall, "episode": model.episode, "pos": model.pos.tolist()})
                frame = model.capture(wall)
                if frame is None:
                    counts["frames_lost"] += 1
                else:
                    due = now + config.latency_ms / 1000.0
                    heapq.heappush(in_flight, (due, counts["frames_sent"], frame))
                    counts["frames_sent"] += 1
                # Late wakes skip frames rather than sending a burst: a camera does not catch up.
                next_frame = max(next_frame + frame_period, now)
            while in_flight and in_flight[0][0] <= now:
                _send(camera, sender.pack(heapq.heappop(in_flight)[2]), tracker_address)
    finally:
        log.write(
            {"event": "stop", "t": time.time(), "episode": model.episode, "collisions": model.collisions}
            | counts
            | {"dropped": dict(receiver.dropped)}
        )
        log.close()
        commands.close()
        camera.close()


def _send(sock: socket.socket, data: bytes, address: tuple[str, int]) -> None:
    # UDP: a full buffer or a closed port loses the datagram, as the network would.
    with contextlib.suppress(BlockingIOError, ConnectionRefusedError):
        sock.sendto(data, address)


def reset(fleet: Fleet, episode: int, positions: np.ndarray, timeout_s: float = 2.0) -> None:
    """Ask the arena of ``fleet`` to place the robots at ``positions`` ``[N, 2]`` for ``episode``.

    Waits for the arena's acknowledgement, resending every 0.2 s; a
    :class:`MarlaxError` when none arrives within ``timeout_s``.
    """
    if fleet.arena is None:
        raise MarlaxError("arena: the fleet file has no arena section")
    key = fleet.fleet_key()
    sender, receiver = protocol.Sender(key, "control"), protocol.Receiver(key, kinds=(protocol.ARENA_ACK,))
    message = protocol.ArenaReset(episode, tuple((float(x), float(y)) for x, y in np.asarray(positions)))
    address = (fleet.arena.host, fleet.arena.command_port)
    deadline = time.monotonic() + timeout_s
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind((fleet.arena.host, 0))
        sock.setblocking(False)
        while time.monotonic() < deadline:
            _send(sock, sender.pack(message), address)
            resend = min(deadline, time.monotonic() + 0.2)
            while (wait := resend - time.monotonic()) > 0:
                select.select([sock], [], [], wait)
                for data, _ in service.drain(sock):
                    envelope = receiver.receive(data)
                    if envelope is not None and envelope.message.episode == episode:
                        return
    raise MarlaxError(f"arena: no acknowledgement of the reset to episode {episode} within {timeout_s:g} s")


def main(argv: list[str] | None = None) -> int:
    """``python -m marlax.deploy.arena --config FLEET.yaml``."""
    return service.main_for("arena", run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
