"""Environments: the contract (:mod:`marlax.envs.core`), worlds and wrappers."""

from marlax.envs.core import Box, Discrete, EnvSpec, EnvState, MultiAgentEnv, make, register, registered

__all__ = ["Box", "Discrete", "EnvSpec", "EnvState", "MultiAgentEnv", "make", "register", "registered"]
