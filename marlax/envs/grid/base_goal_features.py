"""The base/goal worlds' observation features, written once for any array module.

:class:`~marlax.envs.grid.base_goal.BaseGoal` and
:class:`~marlax.envs.grid.base_goal.BaseGoalContinuous` compute their observations
with these functions and ``xp=jax.numpy``; a robot running an exported policy computes
its observation from tracker positions with the same functions and ``xp=numpy``
(:mod:`marlax.deploy.runtime`). This module imports neither JAX nor anything that
does, so the robot side can load it without JAX installed.

Positions are ``(x, y)``; robot ``i`` is paired with target ``i``.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

import numpy as np

OBSERVATIONS = ("position", "table1", "critic")
SIZES = {"position": 4, "table1": 10, "critic": 3}


def features(
    pos: Any, targets: Any, observation: str, normalize: bool, size: float, xp: ModuleType = np
) -> Any:
    """``[2, F]`` float32: each robot's features with itself as the paper's "1st agent".

    ``pos [2, 2]`` the robots' positions, ``targets [2, 2]`` the current task's targets,
    both in world units; divided by ``size`` when ``normalize``. ``observation``:

    * ``"position"`` ``F = 4``: own ``(x, y)``, then the other robot's.
    * ``"table1"`` ``F = 10``: ``(target - robot)`` for robot (self, other) x target
      (1st, 2nd), then ``other - self``.
    * ``"critic"`` ``F = 3``: distances self to its own target, other to its own target,
      self to other.
    """
    if observation not in SIZES:
        raise ValueError(f"observation {observation!r} is not one of {', '.join(OBSERVATIONS)}")
    pos = xp.stack([pos, pos[::-1]])  # [viewer, (self, other), 2]
    scale = size if normalize else 1.0
    if observation == "position":
        out = pos.reshape(2, 4)
    elif observation == "table1":
        # phi_1..8: (target - robot) for robot (self, other) x target (1st, 2nd); phi_9, 10: other - self.
        to_targets = (targets[None, None] - pos[:, :, None]).reshape(2, 8)
        out = xp.concatenate([to_targets, pos[:, 1] - pos[:, 0]], axis=-1)
    else:
        # Each robot is paired with its own target (robot i starts at base/goal i, heads to target i).
        own = xp.stack([targets, targets[::-1]])  # [viewer, (self, other), 2]
        d = xp.linalg.norm(pos - own, axis=-1)
        out = xp.concatenate([d, xp.linalg.norm(pos[:, 1] - pos[:, 0], axis=-1)[:, None]], axis=-1)
    return (out / scale).astype(xp.float32)


def observe(
    pos: Any,
    targets: Any,
    observation: str,
    normalize: bool,
    self_first: bool,
    size: float,
    xp: ModuleType = np,
) -> Any:
    """``[2, F]`` the robots' observations: :func:`features`, or with ``self_first=False`` robot 0's
    features (the paper's order) for both."""
    out = features(pos, targets, observation, normalize, size, xp)
    return out if self_first else xp.broadcast_to(out[0], out.shape)
