"""Drivers: what turns a robot's decision into motion, behind one small interface.

:class:`EmulatorDriver` sends authenticated motion commands to the emulated
arena over UDP. :class:`SpheroDriver` drives a Sphero over Bluetooth with
``spherov2`` (the ``marlax[sphero]`` extra), imported only when one is built;
without hardware here only its pure conversion (:func:`sphero_roll`) is tested.

Directions are unit vectors ``(hx, hy)`` in the arena's frame: ``x`` to the
right, ``y`` upwards.

This module runs on the robots: it imports neither JAX nor anything that does.
"""

from __future__ import annotations

import math
import threading
from typing import Protocol, runtime_checkable

from marlax.deploy import protocol, service
from marlax.deploy.fleet import Fleet
from marlax.errors import MarlaxError


@runtime_checkable
class Driver(Protocol):
    """A robot's motors."""

    def move(self, heading_xy: tuple[float, float], step_px: float) -> None:
        """Move ``step_px`` along the unit direction ``heading_xy``, replacing any move under way."""

    def stop(self) -> None:
        """Stop now."""

    def close(self) -> None:
        """Stop and release the robot."""


class EmulatorDriver:
    """Motion commands to the arena of ``fleet`` for robot ``robot_name``, one datagram each."""

    def __init__(self, fleet: Fleet, robot_name: str):
        if fleet.arena is None:
            raise MarlaxError("driver emulator: the fleet file has no arena section to send commands to")
        robot = fleet.robot(robot_name)
        self.index = robot.index
        self.address = (fleet.arena.host, fleet.arena.command_port)
        self.sender = protocol.Sender(fleet.fleet_key(), robot.name)
        self.sock = service.send_socket()
        self.sent = 0

    def _send(self, motion: protocol.Motion) -> None:
        try:
            self.sock.sendto(self.sender.pack(motion), self.address)
        except (BlockingIOError, ConnectionRefusedError):
            return  # UDP: lost, as on a network; the next control step sends again
        self.sent += 1

    def move(self, heading_xy: tuple[float, float], step_px: float) -> None:
        hx, hy = float(heading_xy[0]), float(heading_xy[1])
        self._send(protocol.Motion(self.index, (hx, hy), float(step_px)))

    def stop(self) -> None:
        self._send(protocol.Motion(self.index, None, 0.0))

    def close(self) -> None:
        if self.sock.fileno() >= 0:
            self.stop()
            self.sock.close()


def sphero_roll(
    heading_xy: tuple[float, float], step_px: float, px_s: float, speed: int
) -> tuple[int, int, float]:
    """``(heading_deg, speed, duration_s)`` for a Sphero move of ``step_px`` along ``heading_xy``.

    Sphero headings are whole degrees clockwise from the robot's aim, which
    calibration points along the arena's ``+y`` (up): up is 0, right 90, down
    180, left 270. The robot rolls at ``speed`` (0-255), covering ``px_s``
    arena pixels per second there, for ``step_px / px_s`` seconds.
    """
    hx, hy = heading_xy
    if not math.isfinite(hx) or not math.isfinite(hy) or math.hypot(hx, hy) == 0:
        raise ValueError(f"heading must be a non-zero finite vector, got {heading_xy!r}")
    if not 0 < speed <= 255 or px_s <= 0 or step_px < 0:
        raise ValueError("speed must be 1-255, px_s positive and step_px at least 0")
    heading = round(math.degrees(math.atan2(hx, hy))) % 360
    return heading, int(speed), step_px / px_s


class SpheroDriver:
    """A Sphero over Bluetooth (``spherov2``), found by its Bluetooth ``name``.

    ``speed`` (0-255) is the roll speed; ``px_s`` the arena pixels per second it
    covers at that speed (calibrate on the arena). A move rolls for the time its
    step takes and a timer then stops it; a new move or stop replaces it.
    """

    def __init__(self, name: str, speed: int = 60, px_s: float = 200.0, timeout_s: float = 10.0):
        try:
            from spherov2 import scanner
            from spherov2.sphero_edu import SpheroEduAPI
        except ImportError:
            raise MarlaxError(
                "driver sphero needs the spherov2 package: pip install 'marlax[sphero]'"
            ) from None
        self.speed, self.px_s = int(speed), float(px_s)
        sphero_roll((0.0, 1.0), 0.0, self.px_s, self.speed)  # checks speed and px_s
        try:
            toy = scanner.find_toy(toy_name=name, timeout=timeout_s)
        except Exception as error:  # the library raises its own errors for a missing toy
            raise MarlaxError(f"driver sphero: cannot find Sphero {name!r}: {error}") from None
        self.api = SpheroEduAPI(toy)
        self.api.__enter__()
        self.lock = threading.Lock()
        self.timer: threading.Timer | None = None

    def _cancel(self) -> None:
        if self.timer is not None:
            self.timer.cancel()
            self.timer = None

    def move(self, heading_xy: tuple[float, float], step_px: float) -> None:
        heading, speed, duration = sphero_roll(heading_xy, step_px, self.px_s, self.speed)
        with self.lock:
            self._cancel()
            self.api.set_heading(heading)
            self.api.set_speed(speed)
            timer = threading.Timer(duration, lambda: self._expire(timer))
            timer.daemon = True
            self.timer = timer
            timer.start()

    def _expire(self, timer: threading.Timer) -> None:
        with self.lock:
            if self.timer is timer:  # a later move replaced this one: keep rolling
                self.timer = None
                self.api.stop_roll()

    def stop(self) -> None:
        with self.lock:
            self._cancel()
            self.api.stop_roll()

    def close(self) -> None:
        self.stop()
        self.api.__exit__(None, None, None)


def make(fleet: Fleet, robot_name: str) -> Driver:
    """The driver the fleet file names for ``robot_name``."""
    robot = fleet.robot(robot_name)
    if robot.driver == "sphero":
        assert robot.sphero is not None  # the fleet file requires it with driver: sphero
        return SpheroDriver(robot.sphero.name)
    return EmulatorDriver(fleet, robot_name)
