"""The contract between a policy and the network it runs: the whole team of a step at once.

A network kind registers under ``network.kind`` (:data:`marlax.registry.NETWORKS`)
with its config dataclass (its own config section) and a ``build`` function::

    build(options, inputs: NetworkInputs) -> Network

and the :class:`Network` it returns maps the team's observations ``[..., N, D]``
(the action mask, the sharing assignment and, when it asks for them, the
world's entities) to per-agent action parameters ``[..., N, A]`` and values
``[..., N]``. Per-agent networks (:mod:`marlax.networks.per_agent`) apply one
parameter set per agent; team networks (:mod:`marlax.networks.team`) may mix
agents freely.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Protocol

import jax

from marlax.envs.core import Entities, MultiAgentEnv
from marlax.sharing.assignment import Assignment

Params = Any


@dataclasses.dataclass(frozen=True)
class NetworkInputs:
    """What a network is built for.

    Attributes:
        env: the world (for what a network reads of it, e.g. the shape of its entities).
        obs_dim: actor input size ``D`` per agent (the agent id included when the scheme appends it).
        action_dim: ``A``, logits or Gaussian means per agent.
        critic_dim: critic input size ``C`` per agent.
        continuous: Gaussian (True) or categorical (False) actions.
        assignment: agent -> parameter set.
    """

    env: MultiAgentEnv
    obs_dim: int
    action_dim: int
    critic_dim: int
    continuous: bool
    assignment: Assignment


class Network(Protocol):
    """A team network. Every array carries leading batch axes ``[...]`` before the agent axis ``N``.

    ``carry_size`` is the width ``H`` of the actor's recurrent state (0: feed-forward, whose
    ``carry [..., N, 0]`` passes through unchanged); ``needs_entities`` asks the policy's callers
    for the world's entities (:class:`~marlax.envs.core.Entities` with the same leading axes).
    """

    carry_size: int
    needs_entities: bool

    def init(self, key: jax.Array) -> dict[str, Params]:
        """Fresh parameters ``{"actor": ..., "critic": ...}``."""
        ...

    def actor(
        self,
        params: Params,
        obs: jax.Array,
        carry: jax.Array,
        first: jax.Array,
        entities: Entities | None = None,
    ) -> tuple[jax.Array, jax.Array, jax.Array]:
        """``obs [..., N, D]``, ``carry [..., N, H]``, ``first [...]`` (True: zero the state first)
        -> logits or means ``[..., N, A]``, log-stds ``[..., N, A]``, next ``carry``."""
        ...

    def actor_sequence(
        self,
        params: Params,
        obs: jax.Array,
        carry: jax.Array,
        first: jax.Array,
        entities: Entities | None = None,
    ) -> tuple[jax.Array, jax.Array]:
        """A rollout ``obs [T, B, N, D]``, ``first [T, B]`` replayed from ``carry [B, N, H]``:
        logits or means and log-stds ``[T, B, N, A]``, gradients through time."""
        ...

    def critic(self, params: Params, critic_in: jax.Array, entities: Entities | None = None) -> jax.Array:
        """``critic_in [..., N, C]`` -> values ``[..., N]`` (per agent, or one team value broadcast)."""
        ...
