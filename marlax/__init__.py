"""marlax: JAX-native cooperative multi-agent reinforcement learning.

``make`` and ``registered`` are re-exported from :mod:`marlax.envs` on first use, so that
``import marlax`` (and importing a module below it that needs no JAX, such as the deployment
runtime or :mod:`marlax.envs.grid.base_goal_features`) does not import JAX.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from marlax.envs.core import make, registered

__version__ = "0.1.0"
__all__ = ["__version__", "make", "registered"]

_LAZY = {"make": "marlax.envs.core", "registered": "marlax.envs.core"}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'marlax' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip this hook
    return value
