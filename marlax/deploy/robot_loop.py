"""A robot's control loop: fresh tracker positions in, the exported policy's move out to the driver.

:class:`RobotLoop` owns the robot's UDP socket on its ``tracker_port`` and a
:class:`~marlax.deploy.protocol.Receiver` for the tracker's positions. Its
:meth:`RobotLoop.execute` drives one model (``"outbound"``, ``"return"``)
until this robot is within the model's success radius of its target, a
deadline passes, or the caller asks it to stop. Each control step (at
``safety.control_hz``) waits for the first positions datagram received after
the step is due, then decides on it at once (:meth:`RobotLoop.decide`, pure)
and commands the driver, so every command rests on positions a moment old
and the decision time (datagram in -> command out) is what it costs to decide.

Safety (see :mod:`marlax.deploy.safety`): whenever either robot's position is
missing or older than ``safety.stale_ms`` (checked at every wake, not only at
control steps), or the next move would bring this robot within the collision
radius (plus the other robot's longest move) of the other's latest position,
the robot stops and holds until fresh positions allow a safe move.

A runtime is anything with the :mod:`marlax.deploy.runtime` interface:
``observe(positions [2, 2]) -> [2, D]``, ``act([2, D]) -> [2]``, ``moves
[A, 2]``, ``targets [2, 2]``, ``success_radius`` and ``collision_radius`` (px);
where it has ``decide(positions, index)`` and ``reset()`` (a recurrent actor's
state), the loop uses those.

This module runs on the robots: it imports neither JAX nor anything that does.
"""

from __future__ import annotations

import select
import time
from collections import Counter, deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from marlax.deploy import protocol, safety, service
from marlax.deploy.driver import Driver
from marlax.deploy.fleet import NUM_ROBOTS, Fleet
from marlax.errors import MarlaxError

MOVE, HOLD, STAY, DONE = "move", "hold", "stay", "done"
POLL_S = 0.02  # longest wait between checks of ``should_stop``


@dataclass(frozen=True)
class Fix:
    """What the robot knows: ``positions`` ``[2, 2]`` px, ``stamps`` ``[2]`` capture times (Unix
    seconds, NaN for a robot never seen) and ``received``, the ``time.perf_counter()`` at which
    the datagram that last changed them arrived."""

    positions: np.ndarray
    stamps: np.ndarray
    received: float


@dataclass(frozen=True)
class Command:
    """One decision: ``kind`` ``"move"`` (``heading`` unit ``(hx, hy)``, ``step_px``, the policy's
    ``action``), ``"stay"`` (a zero move: stop), ``"hold"`` (stop; ``reason`` ``"stale"`` or
    ``"collision_course"``) or ``"done"`` (at the target: stop)."""

    kind: str
    heading: tuple[float, float] | None = None
    step_px: float = 0.0
    action: int | None = None
    reason: str | None = None


@dataclass(frozen=True)
class Outcome:
    """How :meth:`RobotLoop.execute` ended: ``status`` ``"done"`` or ``"failure"`` (``reason``
    ``"timeout"`` or ``"stopped"``), with the moves commanded, holds entered by reason, the time it
    took, and the robot's last known position and distance to its target (px)."""

    status: str
    reason: str | None
    moves: int
    holds: dict[str, int]
    elapsed_s: float
    position: tuple[float, float] | None
    distance_px: float | None
    decision_s: list[float] = field(default_factory=list)


class RobotLoop:
    """Robot ``robot_name`` of ``fleet`` driving ``driver`` with the models in ``runtimes``.

    ``margin_px`` adds to the collision radius in the safety check; ``None`` takes
    the model's longest move (how far the other robot may go before the next step).
    """

    def __init__(
        self,
        fleet: Fleet,
        robot_name: str,
        runtimes: Mapping[str, Any],
        driver: Driver,
        margin_px: float | None = None,
        clock: Callable[[], float] = time.time,
    ):
        robot = fleet.robot(robot_name)
        for model, runtime in runtimes.items():
            moves, targets = np.asarray(runtime.moves), np.asarray(runtime.targets)
            if moves.ndim != 2 or moves.shape[1] != 2 or targets.shape != (NUM_ROBOTS, 2):
                raise MarlaxError(
                    f"robot {robot_name}: model {model!r} must have moves [A, 2] and targets [2, 2], got "
                    f"{moves.shape} and {targets.shape}"
                )
        self.name, self.me = robot.name, robot.index
        self.runtimes, self.driver, self.margin_px, self.clock = dict(runtimes), driver, margin_px, clock
        self.stale_s, self.period_s = fleet.safety.stale_s, fleet.safety.control_period_s
        self.receiver = protocol.Receiver(fleet.fleet_key(), kinds=(protocol.POSITIONS,), clock=clock)
        self.holds: Counter[str] = Counter({reason: 0 for reason in safety.HOLD_REASONS})
        self.backlog_discarded = 0  # datagrams queued between tasks, thrown away unread
        self.decision_times: deque[float] = deque(maxlen=100_000)  # seconds, datagram in -> command out
        self._positions = np.full((NUM_ROBOTS, 2), np.nan)
        self._stamps = np.full(NUM_ROBOTS, np.nan)
        self._received = -np.inf
        index = fleet.robots.index(robot)
        self.sock = service.bind_udp(robot.host, robot.tracker_port, f"robots[{index}].tracker_port")

    @property
    def dropped(self) -> Counter[str]:
        """Datagrams dropped by reason (see :class:`~marlax.deploy.protocol.Receiver`)."""
        return self.receiver.dropped

    def fix(self) -> Fix | None:
        """The latest positions, or ``None`` before any arrived."""
        if not np.isfinite(self._received):
            return None
        return Fix(self._positions.copy(), self._stamps.copy(), self._received)

    def absorb(self, data: bytes, received: float | None = None) -> bool:
        """Take one datagram; ``True`` when it was accepted and brought a newer position."""
        received = time.perf_counter() if received is None else received
        envelope = self.receiver.receive(data)
        if envelope is None:
            return False
        newer = False
        for robot in envelope.message.robots:
            i = robot.index
            if i < NUM_ROBOTS and not robot.stamp <= self._stamps[i]:  # NaN (never seen) compares False
                self._positions[i] = (robot.x, robot.y)
                self._stamps[i] = robot.stamp
                newer = True
        if newer:
            self._received = received
        return newer

    def poll(self, timeout_s: float = 0.0) -> bool:
        """Wait up to ``timeout_s`` for datagrams and take all waiting; ``True`` if any brought news."""
        if timeout_s > 0:
            select.select([self.sock], [], [], timeout_s)
        news = False
        for data, _ in service.drain(self.sock):
            news |= self.absorb(data, time.perf_counter())
        return news

    def _runtime(self, model: str) -> Any:
        if model not in self.runtimes:
            raise MarlaxError(
                f"robot {self.name}: no model {model!r}; loaded: {', '.join(sorted(self.runtimes))}"
            )
        return self.runtimes[model]

    def decide(self, model: str, fix: Fix | None, now: float) -> Command:
        """The command for ``fix`` at ``now`` (Unix seconds) under ``model``.

        No side effects, except that a recurrent runtime's ``decide`` advances its state.
        """
        runtime = self._runtime(model)
        if fix is None or safety.is_stale(fix.stamps, now, self.stale_s):
            return Command(HOLD, reason=safety.STALE)
        positions = fix.positions  # [2, 2], robot i at row i
        if np.linalg.norm(positions[self.me] - np.asarray(runtime.targets)[self.me]) < runtime.success_radius:
            return Command(DONE)
        moves = np.asarray(runtime.moves, np.float64)  # [A, 2]
        if hasattr(runtime, "decide"):
            # The runtime's own step keeps a recurrent actor's state between decisions.
            action = int(runtime.decide(positions.astype(np.float32), self.me))
        else:
            action = int(np.asarray(runtime.act(runtime.observe(positions.astype(np.float32))))[self.me])
        move = moves[action]
        step = float(np.linalg.norm(move))
        if step == 0.0:
            return Command(STAY, action=action)
        margin = float(np.linalg.norm(moves, axis=1).max()) if self.margin_px is None else self.margin_px
        reason = safety.check(
            positions, fix.stamps, now, self.me, move, runtime.collision_radius, self.stale_s, margin
        )
        if reason is not None:
            return Command(HOLD, action=action, reason=reason)
        return Command(
            MOVE, heading=(float(move[0] / step), float(move[1] / step)), step_px=step, action=action
        )

    def execute(
        self, model: str, deadline_s: float, should_stop: Callable[[], bool] = lambda: False
    ) -> Outcome:
        """Drive with ``model`` for at most ``deadline_s`` seconds; see the module docstring."""
        runtime = self._runtime(model)
        if hasattr(runtime, "reset"):
            runtime.reset()  # a recurrent actor starts the episode from its zero state
        start = time.monotonic()
        deadline, next_step = start + deadline_s, start
        holding: str | None = None
        moves, holds, times = 0, Counter(), []

        def hold(reason: str) -> None:
            nonlocal holding
            if holding != reason:
                self.driver.stop()
                self.holds[reason] += 1
                holds[reason] += 1
                holding = reason

        def outcome(status: str, reason: str | None) -> Outcome:
            fix = self.fix()
            position = distance = None
            if fix is not None and np.isfinite(fix.positions[self.me]).all():
                position = (float(fix.positions[self.me, 0]), float(fix.positions[self.me, 1]))
                distance = float(
                    np.linalg.norm(fix.positions[self.me] - np.asarray(runtime.targets)[self.me])
                )
            return Outcome(
                status, reason, moves, dict(holds), time.monotonic() - start, position, distance, times
            )

        self.discard_backlog()
        self.poll()
        while True:
            if should_stop():
                self.driver.stop()
                return outcome("failure", "stopped")
            now = time.monotonic()
            if now >= deadline:
                self.driver.stop()
                return outcome("failure", "timeout")
            fix, wall = self.fix(), self.clock()
            if fix is None or safety.is_stale(fix.stamps, wall, self.stale_s):
                hold(safety.STALE)  # at any wake, not only at a control step
            elif now >= next_step and fix.received - time.perf_counter() + now >= next_step:
                command = self.decide(model, fix, wall)
                if command.kind == DONE:
                    self.driver.stop()
                    times.append(time.perf_counter() - fix.received)
                    return outcome("done", None)
                if command.kind == HOLD:
                    hold(command.reason)
                elif command.kind == STAY:
                    self.driver.stop()
                    holding = None
                else:
                    self.driver.move(command.heading, command.step_px)
                    moves += 1
                    holding = None
                elapsed = time.perf_counter() - fix.received
                times.append(elapsed)
                self.decision_times.append(elapsed)
                next_step = max(next_step + self.period_s, now)
            wake = min(deadline, now + POLL_S)
            if now < next_step:
                wake = min(wake, next_step)
            if fix is not None and holding != safety.STALE:
                # Wake when the positions turn stale, so the robot stops then and not a step later.
                wake = min(wake, now + float(np.nanmin(fix.stamps)) + self.stale_s - wall)
            self.poll(max(wake - time.monotonic(), 0.0))

    def discard_backlog(self) -> int:
        """Throw away, unread, the datagrams that queued while no task ran; how many.

        They are older than any decision may use, and reading them would count a robot that merely
        waited for its next task as receiving out-of-window datagrams. Fresh positions arrive within
        a tracker period; until then the robot holds as stale.
        """
        count = sum(1 for _ in service.drain(self.sock))
        self.backlog_discarded += count
        return count

    def close(self) -> None:
        """Close the socket (the driver belongs to the caller)."""
        self.sock.close()
