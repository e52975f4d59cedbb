"""Learners, registered by ``algo.name`` (:data:`marlax.registry.LEARNERS`).

``build(config, env, placement)`` builds the learner ``config.algo.name`` names;
:mod:`marlax.algos.base` states the protocol every learner follows.
"""

from __future__ import annotations

from typing import Any

from marlax.algos.base import Learner, Placement
from marlax.registry import LEARNERS


def build(config: Any, env: Any, placement: Placement | None = None) -> Learner:
    """The registered learner ``config.algo.name`` for ``config`` on world ``env``."""
    return LEARNERS.get(config.algo.name).build(config, env, placement or Placement())


__all__ = ["LEARNERS", "Learner", "Placement", "build"]
