"""The robots' safety rules: stop and hold on old positions or a move towards a collision.

A robot moves only on the positions the tracker saw: when either robot's
latest position is missing or older than the stale age, or when the move it is
about to make would bring it within the collision radius of the other robot's
latest position, it stops and holds until fresh data allow a safe move. It
never extrapolates where a robot might be.

This module runs on the robots: it imports neither JAX nor anything that does.
"""

from __future__ import annotations

import numpy as np

STALE, COLLISION_COURSE = "stale", "collision_course"
HOLD_REASONS = (STALE, COLLISION_COURSE)


def is_stale(stamps: np.ndarray | None, now: float, stale_s: float) -> bool:
    """Whether the positions captured at ``stamps`` ``[N]`` (Unix seconds; NaN: never seen) are
    too old at ``now``: any missing, or any older than ``stale_s``."""
    if stamps is None:
        return True
    stamps = np.asarray(stamps, np.float64)
    return bool(np.any(~np.isfinite(stamps)) or np.any(now - stamps > stale_s))


def closest_approach(start: np.ndarray, move: np.ndarray, point: np.ndarray) -> float:
    """The least distance from ``point`` ``[2]`` to the segment ``start`` -> ``start + move`` ``[2]``.

    The robot moves in a straight line, so every point of its path counts, not
    only where it ends.
    """
    start, move, point = (np.asarray(a, np.float64) for a in (start, move, point))
    length2 = float(move @ move)
    t = 0.0 if length2 == 0.0 else float(np.clip((point - start) @ move / length2, 0.0, 1.0))
    return float(np.linalg.norm(start + t * move - point))


def check(
    positions: np.ndarray | None,
    stamps: np.ndarray | None,
    now: float,
    me: int,
    move: np.ndarray,
    collision_radius: float,
    stale_s: float,
    margin_px: float = 0.0,
) -> str | None:
    """The reason to hold (``"stale"``, ``"collision_course"``), or ``None`` when the move is safe.

    Args:
        positions: ``[2, 2]`` each robot's latest ``(x, y)`` px, or ``None`` when none arrived.
        stamps: ``[2]`` their capture times (Unix seconds; NaN for a robot never seen).
        now: the time of the decision (Unix seconds).
        me: this robot's row in ``positions``.
        move: ``[2]`` the displacement (px) about to be commanded.
        collision_radius: robots closer than this collide (px).
        stale_s: positions older than this are stale.
        margin_px: added to the radius: how far the other robot may move before the next
            check (both robots decide at once, each on the other's latest position).
    """
    if positions is None or is_stale(stamps, now, stale_s):
        return STALE
    positions = np.asarray(positions, np.float64)
    other = 1 - me
    if closest_approach(positions[me], move, positions[other]) < collision_radius + margin_px:
        # A move away from a robot already too close is allowed: it can only help.
        here = float(np.linalg.norm(positions[me] - positions[other]))
        there = float(np.linalg.norm(positions[me] + np.asarray(move) - positions[other]))
        if not (there > here and closest_approach(positions[me], move, positions[other]) >= here - 1e-9):
            return COLLISION_COURSE
    return None
