"""The tracker: camera frames in, every robot's latest position out to every robot, over UDP.

It receives :class:`~marlax.deploy.protocol.CameraFrame` datagrams on
``tracker.camera_port`` (authenticated like everything else) and keeps each
robot's newest position by capture time. Every ``1 / rate_hz`` seconds it sends
one :class:`~marlax.deploy.protocol.Positions` datagram, unicast, to each
robot's ``(host, tracker_port)``, holding every robot whose latest position is
at most ``safety.stale_ms`` old; an older one is left out, never republished
as fresh, and when no robot is fresh nothing is sent. Each position keeps its
capture stamp, so a robot judges the age of what it sees, not of the datagram.

This module runs on the tracker's machine; it imports neither JAX nor anything that does.
"""

from __future__ import annotations

import contextlib
import select
import threading
import time

from marlax.deploy import protocol, service
from marlax.deploy.fleet import Fleet


class TrackTable:
    """Each robot's newest position by capture stamp (older or reordered frames change nothing)."""

    def __init__(self, indices: list[int]):
        self.indices = set(indices)
        self.latest: dict[int, protocol.RobotPosition] = {}

    def update(self, frame: protocol.CameraFrame) -> None:
        for robot in frame.robots:
            if robot.index not in self.indices:
                continue
            held = self.latest.get(robot.index)
            if held is None or robot.stamp > held.stamp:
                self.latest[robot.index] = robot

    def fresh(self, now: float, stale_s: float) -> protocol.Positions:
        """The positions at most ``stale_s`` old at ``now``, in index order."""
        keep = [r for _, r in sorted(self.latest.items()) if now - r.stamp <= stale_s]
        return protocol.Positions(tuple(keep))


def run(fleet: Fleet, name: str | None = None, stop_event: threading.Event | None = None) -> None:
    """Run the tracker of ``fleet`` until ``stop_event`` is set (``name`` is unused: one tracker)."""
    del name
    stop_event = stop_event or threading.Event()
    key = fleet.fleet_key()
    receiver = protocol.Receiver(key, kinds=(protocol.CAMERA_FRAME,))
    sender = protocol.Sender(key, "tracker")
    table = TrackTable([r.index for r in fleet.robots])
    addresses = [(r.host, r.tracker_port) for r in fleet.robots]
    camera = service.bind_udp(fleet.tracker.host, fleet.tracker.camera_port, "tracker.camera_port")
    out = service.send_socket()
    try:
        print(
            f"tracker: frames on {fleet.tracker.host}:{fleet.tracker.camera_port}, positions at "
            f"{fleet.tracker.rate_hz:g} Hz to " + ", ".join(f"{h}:{p}" for h, p in addresses),
            flush=True,
        )
        period = 1.0 / fleet.tracker.rate_hz
        next_send = time.monotonic()
        while not stop_event.is_set():
            wait = next_send - time.monotonic()
            if wait > 0:
                select.select([camera], [], [], min(wait, 0.1))
            for data, _ in service.drain(camera):
                envelope = receiver.receive(data)
                if envelope is not None:
                    table.update(envelope.message)
            now = time.monotonic()
            if now >= next_send:
                positions = table.fresh(time.time(), fleet.safety.stale_s)
                if positions.robots:
                    datagram = sender.pack(positions)
                    for address in addresses:
                        # UDP: a robot not listening yet loses this datagram.
                        with contextlib.suppress(BlockingIOError, ConnectionRefusedError):
                            out.sendto(datagram, address)
                next_send = max(next_send + period, now)
    finally:
        camera.close()
        out.close()
        print(f"tracker: stopped; dropped {dict(receiver.dropped)}", flush=True)


def main(argv: list[str] | None = None) -> int:
    """``python -m marlax.deploy.tracker --config FLEET.yaml``."""
    return service.main_for("tracker", run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
