"""E(n)-equivariant graph networks for the particle worlds: ``egnn`` and ``e2gn2``.

Both run over the graph of agents and entities that :mod:`marlax.networks.graph` builds (every
present entity sends to every other within ``radius``, 0: all; or, with ``neighbours = k``, only
to its ``k`` nearest of those) and carry two channels per node:
invariant features ``h_i [H]`` and a vector ``x_i [2]``. Inputs:

* ``x_i^0 = p_i - p_bar``: the entity's position relative to the centroid ``p_bar`` of the present
  entities, so that translating the scene changes nothing (EGNN is translation-equivariant; the
  centroid makes its output vector, which drives movement, translation-invariant as a movement
  must be; for E2GN2 it is what makes the first layer's ``u_i^0 phi_u(h_i)`` translation-invariant);
* ``h_i^0 = W_in [one_hot(kind_i), feat_i, ||v_i||, present_i, is_agent_i]`` (plus the one-hot
  agent id when the sharing scheme appends one, and the agent's own input with
  ``observation_features``, which keeps equivariance only where that input is itself invariant:
  off by default). Velocities ``v_i`` enter as vectors through the ``phi_v`` term below.

**EGNN** (Satorras, Hoogeboom and Welling 2021, eqs. 3-6, with the velocity term of eq. 7), per
layer ``l``::

    m_ij      = phi_e(h_i^l, h_j^l, ||x_i^l - x_j^l||^2)
    x_i^{l+1} = x_i^l + C sum_{j != i} (x_i^l - x_j^l) phi_x(m_ij) + phi_v(h_i^l) v_i
    h_i^{l+1} = h_i^l + phi_h(h_i^l, sum_{j != i} C m_ij)

with ``C = 1 / |N(i)|`` (the paper's ``1 / (M - 1)`` on a complete graph; mean over the
neighbours in general). The movement output is ``x_i^L``: because the update adds ``x_i^l``
itself, it starts out as (nearly) the agent's own position, ``x_i^L ~ p_i - p_bar``: the bias
McClellan et al. identify, which pushes every agent away from the centre early in training.

**E2GN2** (McClellan, Haghani, Winder, Huang and Tokekar 2024, arXiv 2410.02581, section 4.2):
the same layer with EGNN's identity coefficient on the previous vector replaced by a learned
invariant scalar::

    u_i^{l+1} = u_i^l phi_u(h_i^l) + C sum_{j != i} (u_i^l - u_j^l) phi_x(m_ij) + phi_v(h_i^l) v_i
    m_ij      = phi_e(h_i^l, h_j^l, ||u_i^l - u_j^l||^2),   u_i^0 = x_i^0

``phi_u`` ends in a zero-bias linear layer, so over random initialisations its output is symmetric
about zero and the expected output vector is zero whatever the agent's position: exploration
starts unbiased (tested: the mean over initialisations vanishes for E2GN2 and points along the
position for EGNN). The velocity term ``phi_v`` is ours (the E2GN2 paper does not say how it
feeds velocities); it is EGNN's own.

Outputs. Invariant features ``h_i^L`` drive every action that is not a movement and the value
(the critic is a second network of the same kind; its value head reads ``h_i^L`` only, so
the critic's input enters only with ``observation_features``). The particle worlds' five actions
are ``0`` no-op and ``1..4`` left, right, down, up: unit directions ``d_k = (-1, 0), (1, 0),
(0, -1), (0, 1)``. Their logits (or, with continuous actions, Gaussian means: the world applies
``a_2 - a_1, a_4 - a_3`` as the force, so the mean force is ``2 x_i^L``) are::

    logit_k = <x_i^L, d_k>    (k = 1..4; E2GN2: u_i^L)
    logit_0 = w_0 . h_i^L + b_0    (the per-set head of the parameter set)

so a rotation of the scene by a quarter turn permutes the movement logits, any rotation rotates
the vector, and the no-op logit and the value do not change (tested to 1e-5). The per-set head
``[K, H, 5]`` is the team network's; its movement columns are unused (their gradient is zero),
which keeps the head's shape that of every other team network.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

from marlax.envs.core import Entities
from marlax.errors import MarlaxError
from marlax.fields import doc
from marlax.networks.base import NetworkInputs, Params
from marlax.networks.graph import (
    NEIGHBOURS_DEFAULT,
    NEIGHBOURS_DOC,
    EdgeMLP,
    NodeUpdate,
    adjacency,
    check_graph,
    entity_kinds,
    gather,
    nearest,
    neighbour_weights,
    node_inputs,
)
from marlax.networks.mlp import ACTIVATIONS, Dense
from marlax.networks.team import TeamNetwork
from marlax.registry import NETWORKS

VARIANTS = ("egnn", "e2gn2")
MOVES = np.array([[0, 0], [-1, 0], [1, 0], [0, -1], [0, 1]], np.float32)
"""Unit direction of each particle-world action (no-op, left, right, down, up); zero: not a move."""


class Scalar(nn.Module):
    """An invariant scalar of features ``[..., F]`` -> ``[..., 1]``: one hidden layer, a last layer of
    gain ``gain`` without bias (so its sign is symmetric over initialisations)."""

    width: int
    gain: float
    activation: str = "tanh"

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        act = ACTIVATIONS[self.activation]
        x = act(Dense(self.width, kernel_init=nn.initializers.orthogonal(np.sqrt(2)))(x))
        return Dense(1, use_bias=False, kernel_init=nn.initializers.orthogonal(self.gain))(x)


class EquivariantGraph(nn.Module):
    """``(z [..., N, Z], entities)`` -> invariant agent features ``[..., N, hidden]`` and equivariant
    agent vectors ``[..., N, 2]`` (see the module docstring for the equations).

    ``reads``: how many trailing columns of ``z`` join the agents' invariant inputs (0: none).
    """

    num_agents: int
    num_kinds: int
    variant: str = "egnn"
    hidden: int = 64
    layers: int = 2
    radius: float = 0.0
    activation: str = "tanh"
    velocity: bool = True
    reads: int = 0
    neighbours: int = 0

    @nn.compact
    def __call__(self, z: jax.Array, entities: Entities) -> tuple[jax.Array, jax.Array]:
        act = ACTIVATIONS[self.activation]
        agent_inputs = z[..., z.shape[-1] - self.reads :] if self.reads else None
        nodes = node_inputs(
            entities, self.num_kinds, self.num_agents, agent_inputs, "norm" if self.velocity else "none"
        )
        h = act(Dense(self.hidden, kernel_init=nn.initializers.orthogonal(np.sqrt(2)), name="embed")(nodes))
        present = entities.present.astype(jnp.float32)[..., None]  # [..., E, 1]
        centroid = (entities.pos * present).sum(-2, keepdims=True) / jnp.maximum(
            present.sum(-2, keepdims=True), 1
        )
        x = (entities.pos - centroid) * present  # [..., E, 2]; absent entities send nothing anyway
        if self.neighbours:  # [..., E, K] each: the k nearest senders, C on the real edges
            index, weights = nearest(entities, self.radius, self.neighbours)
        else:  # [..., E, E], C on the edges
            index, weights = None, neighbour_weights(adjacency(entities, self.radius))
        for layer in range(self.layers):
            senders = x[..., None, :, :] if index is None else gather(x, index)
            rel = x[..., :, None, :] - senders  # [..., E(i), E|K(j), 2]: x_i - x_j
            d2 = jnp.sum(rel * rel, axis=-1, keepdims=True)
            message = EdgeMLP(self.hidden, self.activation, name=f"message_{layer}")
            m = message(h, d2, index)  # [..., E, E|K, H]
            # A small last layer for phi_x (as Satorras et al.'s code does) keeps early updates gentle.
            coef = Scalar(self.hidden, 0.01, self.activation, name=f"phi_x_{layer}")(m)  # [..., E, E, 1]
            update = jnp.einsum("...ij,...ijc->...ic", weights, rel * coef)
            if self.velocity:
                update = (
                    update
                    + Scalar(self.hidden, 0.01, self.activation, name=f"phi_v_{layer}")(h) * entities.vel
                )
            if self.variant == "e2gn2":
                x = x * Scalar(self.hidden, 1.0, self.activation, name=f"phi_u_{layer}")(h) + update
            else:
                x = x + update
            aggregated = jnp.einsum("...ij,...ijh->...ih", weights, m)
            h = NodeUpdate(self.activation, name=f"update_{layer}")(h, aggregated)
        n = self.num_agents
        return h[..., :n, :], x[..., :n, :]


class InvariantTorso(nn.Module):
    """The critic's torso: an :class:`EquivariantGraph`'s invariant agent features only."""

    graph: EquivariantGraph

    def __call__(self, z: jax.Array, entities: Entities) -> jax.Array:
        return self.graph(z, entities)[0]


class EquivariantNetwork(TeamNetwork):
    """A team network whose actor returns movement logits from the equivariant vector and the other
    action parameters from the invariant features through the per-set heads."""

    def __init__(self, actor: EquivariantGraph, critic: EquivariantGraph, inputs: NetworkInputs):
        super().__init__(actor, InvariantTorso(critic), inputs, needs_entities=True)
        self.moves = jnp.asarray(MOVES[: inputs.action_dim])  # [A, 2]
        self.is_move = jnp.asarray(np.any(MOVES[: inputs.action_dim] != 0, axis=-1))  # [A]

    def _actor_width(self, torso_params: Params, obs: jax.Array, entities: Entities | None) -> int:
        """The actor's heads read the invariant features ``[..., N, H]`` (the torso also returns vectors)."""
        return self.actor_torso.hidden

    def features(self, params: Params, obs: jax.Array, entities: Entities) -> tuple[jax.Array, jax.Array]:
        """The actor's invariant features ``[..., N, H]`` and movement vectors ``[..., N, 2]``
        (``params``: the actor's parameters)."""
        return self.actor_torso.apply(params["torso"], obs, entities)

    def actor(self, params, obs, carry, first, entities=None):
        h, vector = self.features(params, obs, entities)
        head = self._per_set({"w": params["head"], "b": params["bias"], "s": params["log_std"]})
        invariant = jnp.einsum("...nf,nfa->...na", h, head["w"]) + head["b"]
        movement = jnp.einsum("...nc,ac->...na", vector, self.moves)  # <x_i^L, d_k>
        out = jnp.where(self.is_move, movement, invariant)
        log_std = head["s"] if self.inputs.continuous else jnp.zeros_like(head["s"])
        return out, jnp.broadcast_to(log_std, out.shape), carry


@dataclasses.dataclass(frozen=True)
class EGNNConfig:
    """E(n)-equivariant graph network, Satorras et al. 2021 (``marlax.networks.egnn``)."""

    kind: str = doc("egnn", "network kind (see `marlax train --help` for every kind's section)")
    hidden: int = doc(64, "width of the invariant features and of the message MLPs")
    layers: int = doc(2, "equivariant message-passing layers")
    radius: float = doc(
        0.0, "communication radius in the world's coordinates: entities farther apart send nothing (0: all)"
    )
    activation: Literal["tanh", "relu"] = doc("tanh", "hidden activation")
    velocity: bool = doc(True, "velocities enter (their norm as a feature, the vector through phi_v)")
    observation_features: bool = doc(
        False, "agents' invariant inputs also read the actor's / critic's input (equivariant only if it is)"
    )
    neighbours: int = doc(NEIGHBOURS_DEFAULT, NEIGHBOURS_DOC)

    def __post_init__(self) -> None:
        check_graph(self)


@dataclasses.dataclass(frozen=True)
class E2GN2Config(EGNNConfig):
    """Exploration-enhanced EGNN, McClellan et al. 2024 (``marlax.networks.egnn``)."""

    kind: str = doc("e2gn2", "network kind (see `marlax train --help` for every kind's section)")


def _check_world(kind: str, inputs: NetworkInputs) -> None:
    from marlax.envs.particle.world import ParticleWorld

    world = inputs.env.unwrapped
    if not isinstance(world, ParticleWorld) or inputs.action_dim != len(MOVES):
        raise MarlaxError(
            f"network.kind={kind} drives movement actions from its equivariant vector and needs a particle "
            f"world (actions no-op, left, right, down, up); {inputs.env.spec.name} is not one"
        )


def _builder(variant: str):
    def build(options: EGNNConfig, inputs: NetworkInputs) -> EquivariantNetwork:
        _check_world(variant, inputs)
        kinds = entity_kinds(inputs.env)
        n = inputs.env.spec.num_agents
        shared = dict(
            num_agents=n,
            num_kinds=kinds,
            variant=variant,
            hidden=options.hidden,
            layers=options.layers,
            radius=options.radius,
            activation=options.activation,
            velocity=options.velocity,
            neighbours=options.neighbours,
        )
        ids = n if inputs.assignment.agent_id else 0  # the one-hot id the policy appends is invariant
        actor_reads = inputs.obs_dim if options.observation_features else ids
        critic_reads = inputs.critic_dim if options.observation_features else 0
        actor = EquivariantGraph(**shared, reads=actor_reads)
        critic = EquivariantGraph(**shared, reads=critic_reads)
        return EquivariantNetwork(actor, critic, inputs)

    build.__doc__ = f"The ``{variant}`` kind: :class:`EquivariantGraph` actor and critic."
    return build


NETWORKS.register(
    "egnn", EGNNConfig, _builder("egnn"), "E(n)-equivariant graph network (Satorras et al. 2021)"
)
NETWORKS.register(
    "e2gn2",
    E2GN2Config,
    _builder("e2gn2"),
    "exploration-enhanced equivariant graph network (McClellan et al. 2024)",
)
