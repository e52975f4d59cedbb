"""Environments: the contract (:mod:`marlax.envs.core`), worlds and wrappers.

The contract's names are re-exported from :mod:`marlax.envs.core` on first use, so that
importing a module of this package that needs no JAX (such as
:mod:`marlax.envs.grid.base_goal_features`) does not import JAX.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from marlax.envs.core import Box, Discrete, EnvSpec, EnvState, MultiAgentEnv, make, register, registered

__all__ = ["Box", "Discrete", "EnvSpec", "EnvState", "MultiAgentEnv", "make", "register", "registered"]


def __getattr__(name: str) -> Any:
    if name not in __all__:
        raise AttributeError(f"module 'marlax.envs' has no attribute {name!r}")
    value = getattr(importlib.import_module("marlax.envs.core"), name)
    globals()[name] = value  # later lookups skip this hook
    return value
