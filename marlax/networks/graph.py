"""Message passing over the graph of agents and the world's entities (``network.kind = "gnn"``).

The graph's nodes are the ``E`` entities of :meth:`~marlax.envs.core.MultiAgentEnv.entities`
(agents first, then landmarks, food, shelves, ...). Node ``e`` starts from

    h_e^0 = W_in [one_hot(kind_e), feat_e, vel_e, present_e, is_agent_e, z_e]

where ``z_e`` is the network's per-agent input (the actor's observation, or the critic's input:
the observation or, for a centralised critic, the global state with a one-hot id) for agent nodes
and zeros for the others (``observation_features = false`` leaves it out). Each of ``layers``
rounds of message passing computes, for every edge ``j -> i`` of the graph,

    m_ij = phi_e(h_i, h_j, x_j - x_i, ||x_j - x_i||)
    h_i' = h_i + phi_h(h_i, mean_{j in N(i)} m_ij)

with ``phi_e`` and ``phi_h`` one-hidden-layer MLPs of width ``hidden`` and ``N(i)`` the present
entities other than ``i`` within ``radius`` of it (the communication radius, in the world's own
coordinates; 0: every entity), or with ``neighbours = k`` only the ``k`` nearest of those. The
agents' final features ``[..., N, hidden]`` go to the team network's per-set heads
(:class:`~marlax.networks.team.TeamNetwork`), so every sharing scheme applies to the heads. The
observation paper names its GNN without defining it; this is the message-passing network of Gilmer
et al. (2017) with relative positions on the edges, chosen so that a GNN that ignores the graph
reduces to the MLP on the same observation. Means over the neighbours (not sums) keep the features'
scale independent of the number of entities.

Two ways to build the graph, the same equations on both:

* all pairs (``neighbours = 0``, the default and the papers' graph): messages on a dense
  ``[E, E]`` grid, masked by the adjacency; its cost per entity grows with ``E``;
* the ``k`` nearest (``neighbours = k``): each entity's ``k`` nearest senders within ``radius`` are
  found on the positions alone (``lax.top_k`` over ``[E, E]`` squared distances, 2 numbers per
  pair) and the message MLPs run on the gathered ``[E, k]`` pairs only, so their cost per entity
  stays flat as the team grows. With ``k`` at least ``E - 1`` it is the all-pairs graph (tested
  to float rounding: the sums run in another order). Ties in distance go to the lower index.

The helpers here (kinds, adjacency, neighbourhoods, gathers, edge MLPs) are shared with
:mod:`marlax.networks.egnn`.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

from marlax.envs.core import Entities, MultiAgentEnv
from marlax.errors import MarlaxError
from marlax.fields import check, doc
from marlax.networks.base import NetworkInputs
from marlax.networks.mlp import ACTIVATIONS, Dense
from marlax.networks.team import TeamNetwork
from marlax.registry import NETWORKS


def entity_kinds(env: MultiAgentEnv) -> int:
    """How many entity kinds ``env`` has (the largest ``kind`` of its first state, plus one).

    Kinds are fixed per world (documented in each world's ``entities``), so one reset tells them.
    """
    try:
        state = env.reset(jax.random.PRNGKey(0))[1]
        entities = env.entities(state)
    except TypeError as err:  # MultiAgentEnv.entities raises TypeError for worlds without one
        raise MarlaxError(f"graph networks need the world's entities: {err}") from None
    return int(np.max(np.asarray(entities.kind))) + 1


def adjacency(entities: Entities, radius: float) -> jax.Array:
    """``[..., E, E]`` bool, ``[i, j]`` True where ``j`` sends to ``i``: both present, ``i != j``,
    and (``radius > 0``) no farther apart than ``radius``."""
    present = entities.present
    e = present.shape[-1]
    edges = present[..., :, None] & present[..., None, :] & ~jnp.eye(e, dtype=jnp.bool_)
    if radius > 0:
        rel = entities.pos[..., None, :, :] - entities.pos[..., :, None, :]  # [..., E, E, 2]
        edges = edges & (jnp.sum(rel * rel, axis=-1) <= radius * radius)
    return edges


def neighbour_weights(edges: jax.Array) -> jax.Array:
    """``[..., E, E]`` float: ``1 / |N(i)|`` on the edges into ``i``, 0 elsewhere (a node with no
    neighbour receives nothing)."""
    edges = edges.astype(jnp.float32)
    return edges / jnp.maximum(edges.sum(axis=-1, keepdims=True), 1.0)


def nearest(entities: Entities, radius: float, k: int) -> tuple[jax.Array, jax.Array]:
    """The ``k`` nearest senders of every entity: indices ``[..., E, K]`` and weights ``[..., E, K]``
    (``1 / |N(i)|`` on real edges, 0 on the slots of an entity with fewer than ``k`` neighbours),
    ``K = min(k, E)``; the neighbours are those of :func:`adjacency` with the same ``radius``."""
    edges = adjacency(entities, radius)  # [..., E, E]
    rel = entities.pos[..., None, :, :] - entities.pos[..., :, None, :]
    score = jnp.where(edges, -jnp.sum(rel * rel, axis=-1), -jnp.inf)
    top, index = jax.lax.top_k(score, min(k, edges.shape[-1]))  # nearest first
    valid = (top > -jnp.inf).astype(jnp.float32)
    return index, valid / jnp.maximum(valid.sum(axis=-1, keepdims=True), 1.0)


def gather(x: jax.Array, index: jax.Array) -> jax.Array:
    """``x [..., E, F]`` at the senders ``index [..., E, K]``: ``[..., E, K, F]``."""
    return jnp.take_along_axis(x[..., None, :, :], index[..., None], axis=-2)


def node_inputs(
    entities: Entities, num_kinds: int, num_agents: int, agent_inputs: jax.Array | None, velocity: str
) -> jax.Array:
    """``[..., E, F]`` node inputs: kind one-hot, features, velocity (``"vector"``: ``vel``;
    ``"norm"``: ``||vel||``, invariant under rotations; ``"none"``), presence, agent flag, and
    ``agent_inputs [..., N, Z]`` on the agent nodes (zeros elsewhere)."""
    e = entities.kind.shape[-1]
    lead = entities.kind.shape[:-1]
    parts = [jax.nn.one_hot(entities.kind, num_kinds), entities.feat]
    if velocity == "vector":
        parts.append(entities.vel)
    elif velocity == "norm":
        parts.append(jnp.sqrt(jnp.sum(entities.vel * entities.vel, axis=-1, keepdims=True) + 1e-12))
    agent = jnp.broadcast_to((jnp.arange(e) < num_agents).astype(jnp.float32), (*lead, e))
    parts += [entities.present.astype(jnp.float32)[..., None], agent[..., None]]
    if agent_inputs is not None:
        z = jnp.broadcast_to(agent_inputs, (*lead, *agent_inputs.shape[-2:]))
        pad = jnp.zeros((*lead, e - num_agents, z.shape[-1]), z.dtype)
        parts.append(jnp.concatenate([z, pad], axis=-2))
    return jnp.concatenate([p.astype(jnp.float32) for p in parts], axis=-1)


NEIGHBOURS_DEFAULT = 0
NEIGHBOURS_DOC = (
    "each entity hears only its k nearest within the radius, gathered, so the cost per agent stays flat "
    "as the team grows (0: every entity, the all-pairs graph)"
)


def check_graph(options: object) -> None:
    """The checks every graph kind's section shares (``hidden``, ``layers``, ``radius``, ``neighbours``)."""
    hidden, layers = options.hidden, options.layers  # type: ignore[attr-defined]
    radius, neighbours = options.radius, options.neighbours  # type: ignore[attr-defined]
    check(hidden >= 1, f"network.hidden must be >= 1, got {hidden}")
    check(layers >= 1, f"network.layers must be >= 1, got {layers}")
    check(radius >= 0, f"network.radius must be >= 0 (0: every entity), got {radius}")
    check(neighbours >= 0, f"network.neighbours must be >= 0 (0: every entity), got {neighbours}")


class EdgeMLP(nn.Module):
    """``phi([h_i, h_j, e_ij])`` for every pair: ``h [..., E, H]``, ``e [..., E, E, G]`` ->
    ``[..., E, E, width]``, one hidden layer; with ``index [..., E, K]`` (the senders of
    :func:`nearest`) only those pairs: ``e [..., E, K, G]`` -> ``[..., E, K, width]``.

    The first layer's product with the concatenation is written as the sum of three products,
    ``W_a h_i + W_b h_j + W_c e_ij``, so the node terms cost ``E`` rows each instead of ``E^2``.
    """

    width: int
    activation: str = "tanh"

    @nn.compact
    def __call__(self, h: jax.Array, edge: jax.Array, index: jax.Array | None = None) -> jax.Array:
        act = ACTIVATIONS[self.activation]
        init = nn.initializers.orthogonal(np.sqrt(2))
        receiver = Dense(self.width, kernel_init=init, name="receiver")(h)  # [..., E, W]
        sender = Dense(self.width, kernel_init=init, use_bias=False, name="sender")(h)
        senders = sender[..., None, :, :] if index is None else gather(sender, index)  # [..., E, E|K, W]
        pair = Dense(self.width, kernel_init=init, use_bias=False, name="edge")(edge)  # [..., E, E|K, W]
        x = act(receiver[..., :, None, :] + senders + pair)
        return act(Dense(self.width, kernel_init=init, name="out")(x))


class NodeUpdate(nn.Module):
    """``h + phi_h([h, aggregated])``: ``[..., E, H]`` -> ``[..., E, H]`` (residual, one hidden layer)."""

    activation: str = "tanh"

    @nn.compact
    def __call__(self, h: jax.Array, aggregated: jax.Array) -> jax.Array:
        act = ACTIVATIONS[self.activation]
        width = h.shape[-1]
        x = act(
            Dense(width, kernel_init=nn.initializers.orthogonal(np.sqrt(2)))(
                jnp.concatenate([h, aggregated], -1)
            )
        )
        return h + Dense(width, kernel_init=nn.initializers.orthogonal(1.0))(x)


class MessagePassing(nn.Module):
    """The ``gnn`` torso: ``(x [..., N, Z], entities)`` -> agent features ``[..., N, hidden]``."""

    num_agents: int
    num_kinds: int
    hidden: int = 64
    layers: int = 2
    radius: float = 0.0
    activation: str = "tanh"
    observation_features: bool = True
    neighbours: int = 0

    @nn.compact
    def __call__(self, x: jax.Array, entities: Entities) -> jax.Array:
        act = ACTIVATIONS[self.activation]
        z = x if self.observation_features else None
        nodes = node_inputs(entities, self.num_kinds, self.num_agents, z, "vector")
        h = act(Dense(self.hidden, kernel_init=nn.initializers.orthogonal(np.sqrt(2)), name="embed")(nodes))
        pos = entities.pos
        if self.neighbours:
            index, weights = nearest(entities, self.radius, self.neighbours)  # [..., E, K] each
            rel = gather(pos, index) - pos[..., :, None, :]  # [..., E(i), K(j), 2] x_j - x_i
        else:
            index, weights = None, neighbour_weights(adjacency(entities, self.radius))  # [..., E, E]
            rel = pos[..., None, :, :] - pos[..., :, None, :]  # [..., E(i), E(j), 2] x_j - x_i
        dist = jnp.sqrt(jnp.sum(rel * rel, axis=-1, keepdims=True) + 1e-12)
        edge = jnp.concatenate([rel, dist], axis=-1)
        for layer in range(self.layers):
            messages = EdgeMLP(self.hidden, self.activation, name=f"message_{layer}")(h, edge, index)
            aggregated = jnp.einsum("...ij,...ijh->...ih", weights, messages)
            h = NodeUpdate(self.activation, name=f"update_{layer}")(h, aggregated)
        return h[..., : self.num_agents, :]


@dataclasses.dataclass(frozen=True)
class GNNConfig:
    """Message passing over the agent-and-entity graph (``marlax.networks.graph``)."""

    kind: str = doc("gnn", "network kind (see `marlax train --help` for every kind's section)")
    hidden: int = doc(64, "width of node features and of the message and update MLPs")
    layers: int = doc(2, "rounds of message passing")
    radius: float = doc(
        0.0, "communication radius in the world's coordinates: entities farther apart send nothing (0: all)"
    )
    activation: Literal["tanh", "relu"] = doc("tanh", "hidden activation")
    observation_features: bool = doc(
        True, "agent nodes also read the agent's actor or critic input (its observation or the global state)"
    )
    neighbours: int = doc(NEIGHBOURS_DEFAULT, NEIGHBOURS_DOC)

    def __post_init__(self) -> None:
        check_graph(self)


def build(options: GNNConfig, inputs: NetworkInputs) -> TeamNetwork:
    """The ``gnn`` kind: one :class:`MessagePassing` torso for the actor and one for the critic."""
    kinds = entity_kinds(inputs.env)
    n = inputs.env.spec.num_agents
    fields = {f.name: getattr(options, f.name) for f in dataclasses.fields(options) if f.name != "kind"}
    return TeamNetwork(
        MessagePassing(n, kinds, **fields), MessagePassing(n, kinds, **fields), inputs, needs_entities=True
    )


NETWORKS.register(
    "gnn", GNNConfig, build, "message passing over the agents and the world's entities (communication radius)"
)
