"""The Multi-Agent Transformer's network (Wen et al., 2022): an encoder of the team's observations
that gives every agent's value, and a decoder that emits the agents' actions one after another.

With ``o [..., N, D]`` the team's observations (agent order is the decoding order) and ``a_i``
agent ``i``'s action::

    Z    = Encoder(o)                              [..., N, d]  self-attention over all agents
    V_i  = ValueHead(Z_i)                          [..., N]     each agent's value from its encoding
    s    = (start, onehot(a_0), ..., onehot(a_N-2))  [..., N, A+1]  the actions shifted by one
    l    = Decoder(s, Z)                           [..., N, A]  logits of agent i given a_0..a_i-1

``Encoder``: ``LN -> Dense(d) -> GELU -> LN``, then ``blocks`` encoder blocks ``x = LN(x +
Attn(x, x)); x = LN(x + FF(x))``. ``Decoder``: ``Dense(d, no bias) -> GELU -> LN`` on the shifted
one-hot actions, then ``blocks`` decoder blocks ``x = LN(x + CausalAttn(x, x)); x = LN(Z +
CausalAttn(query=Z, key=value=x)); x = LN(x + FF(x))`` and the head ``Dense(d) -> GELU -> LN ->
Dense(A)``. Both attentions of a decoder block are causal, so agent ``i``'s logits read the
encodings of all agents but only the actions of agents ``0..i-1``; the cross-attention takes its
queries from the encoder and its keys and values from the decoder's own stream, as MAT's
implementation does. ``FF`` is ``Dense(d) -> GELU -> Dense(d)``; GELU is the exact (erf) one.
Initialisation follows MAT's code: orthogonal weights, gain ``sqrt 2`` before a GELU and 0.01
elsewhere (attention projections, the feed-forward outputs and both heads), zero biases.

Acting decodes the agents in order inside the compiled program (a ``lax.scan`` over agents, each
step running the decoder on the actions chosen so far and taking row ``i``); training decodes all
agents at once from the actions taken (teacher forcing), which gives the same logits. MAT has no
per-agent parameter sets: one transformer serves every agent (``sharing.scheme=full``, or
``full+id`` with the one-hot id appended to each observation); it needs discrete actions.

The parameters keep marlax's ``{"actor", "critic"}`` split: ``actor`` holds the encoder and the
decoder (acting needs both), ``critic`` the value head, which reads the actor's encoder, so
values come from :meth:`MATPolicy.values` with the whole parameters and the value loss trains the
encoder as in MAT. :class:`MATPolicy` is the :class:`~marlax.networks.policy.Policy` of this
network (:func:`marlax.policy.load` and evaluation get it through the network's ``policy_class``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import flax.linen as nn
import jax
import jax.numpy as jnp

from marlax.envs.core import Entities
from marlax.errors import MarlaxError
from marlax.fields import check, doc
from marlax.networks.base import NetworkInputs, Params
from marlax.networks.mlp import Dense
from marlax.networks.policy import Policy, PolicyOutput, masked_logits
from marlax.registry import NETWORKS
from marlax.sharing.assignment import Assignment

RELU_GAIN = math.sqrt(2.0)  # MAT's "activate" gain (torch's calculate_gain("relu"))
SMALL_GAIN = 0.01


def _dense(features: int, gain: float, **kwargs: Any) -> nn.Dense:
    return Dense(features, kernel_init=nn.initializers.orthogonal(gain), **kwargs)


def _gelu(x: jax.Array) -> jax.Array:
    return nn.gelu(x, approximate=False)


@dataclasses.dataclass(frozen=True)
class MATNetworkConfig:
    """The Multi-Agent Transformer (defaults: MAT's SMAC settings, 1 block, 64 wide, 1 head)."""

    kind: str = doc("mat", "network kind (see `marlax train --help` for every kind's section)")
    blocks: int = doc(1, "encoder blocks and decoder blocks, each (MAT's n_block)")
    dim: int = doc(64, "width of the embeddings and of every block (MAT's n_embd)")
    heads: int = doc(1, "attention heads (MAT's n_head; network.dim must be divisible by it)")

    def __post_init__(self) -> None:
        for name in ("blocks", "dim", "heads"):
            value = getattr(self, name)
            check(value >= 1, f"network.{name} must be >= 1, got {value}")
        check(
            self.dim % self.heads == 0,
            f"network.dim ({self.dim}) must be divisible by network.heads ({self.heads})",
        )


class Attention(nn.Module):
    """Multi-head attention ``query [..., n, d]`` over ``key_value [..., m, d]`` -> ``[..., n, d]``;
    ``causal``: query ``i`` sees keys ``0..i`` only."""

    dim: int
    heads: int
    causal: bool

    @nn.compact
    def __call__(self, query: jax.Array, key_value: jax.Array) -> jax.Array:
        width = self.dim // self.heads

        def project(x: jax.Array, name: str) -> jax.Array:  # [..., n, d] -> [..., n, h, c]
            y = _dense(self.dim, SMALL_GAIN, name=name)(x)
            return y.reshape(*y.shape[:-1], self.heads, width)

        q, k, v = project(query, "query"), project(key_value, "key"), project(key_value, "value")
        scores = jnp.einsum("...qhc,...khc->...hqk", q, k) / math.sqrt(width)  # [..., h, n, m]
        if self.causal:
            allowed = jnp.tril(jnp.ones((query.shape[-2], key_value.shape[-2]), bool))
            scores = jnp.where(allowed, scores, -1e9)
        out = jnp.einsum("...hqk,...khc->...qhc", jax.nn.softmax(scores, axis=-1), v)
        return _dense(self.dim, SMALL_GAIN, name="out")(out.reshape(*out.shape[:-2], self.dim))


class FeedForward(nn.Module):
    """``Dense(d) -> GELU -> Dense(d)`` on every row."""

    dim: int

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        return _dense(self.dim, SMALL_GAIN)(_gelu(_dense(self.dim, RELU_GAIN)(x)))


class EncodeBlock(nn.Module):
    """``x = LN(x + Attn(x, x)); LN(x + FF(x))``: ``[..., N, d] -> [..., N, d]``."""

    dim: int
    heads: int

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        x = nn.LayerNorm()(x + Attention(self.dim, self.heads, causal=False)(x, x))
        return nn.LayerNorm()(x + FeedForward(self.dim)(x))


class DecodeBlock(nn.Module):
    """Causal self-attention over the action stream, causal cross-attention from the encodings:
    ``x [..., N, d], z [..., N, d] -> [..., N, d]``."""

    dim: int
    heads: int

    @nn.compact
    def __call__(self, x: jax.Array, z: jax.Array) -> jax.Array:
        x = nn.LayerNorm()(x + Attention(self.dim, self.heads, causal=True)(x, x))
        x = nn.LayerNorm()(z + Attention(self.dim, self.heads, causal=True)(z, x))
        return nn.LayerNorm()(x + FeedForward(self.dim)(x))


class Encoder(nn.Module):
    """``obs [..., N, D] -> Z [..., N, d]``."""

    dim: int
    heads: int
    blocks: int

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        x = _gelu(_dense(self.dim, RELU_GAIN)(nn.LayerNorm()(obs)))
        x = nn.LayerNorm()(x)
        for _ in range(self.blocks):
            x = EncodeBlock(self.dim, self.heads)(x)
        return x


class ValueHead(nn.Module):
    """``Z [..., N, d] -> V [..., N]``: ``Dense(d) -> GELU -> LN -> Dense(1)``."""

    dim: int

    @nn.compact
    def __call__(self, z: jax.Array) -> jax.Array:
        h = nn.LayerNorm()(_gelu(_dense(self.dim, RELU_GAIN)(z)))
        return _dense(1, SMALL_GAIN)(h)[..., 0]


class Decoder(nn.Module):
    """``shifted [..., N, A+1]`` (the shifted one-hot actions) and ``Z [..., N, d]`` -> logits
    ``[..., N, A]``."""

    dim: int
    heads: int
    blocks: int
    action_dim: int

    @nn.compact
    def __call__(self, shifted: jax.Array, z: jax.Array) -> jax.Array:
        x = nn.LayerNorm()(_gelu(_dense(self.dim, RELU_GAIN, use_bias=False)(shifted)))
        for _ in range(self.blocks):
            x = DecodeBlock(self.dim, self.heads)(x, z)
        h = nn.LayerNorm()(_gelu(_dense(self.dim, RELU_GAIN)(x)))
        return _dense(self.action_dim, SMALL_GAIN)(h)


def shifted_actions(action: jax.Array, action_dim: int) -> jax.Array:
    """Decoder input ``[..., N, A+1]`` of the actions ``[..., N]``: row 0 the start token (a one in
    column 0), row ``i`` the one-hot action of agent ``i - 1`` in columns ``1..A``."""
    onehot = jax.nn.one_hot(action[..., :-1], action_dim)  # [..., N-1, A]
    rows = jnp.concatenate([jnp.zeros((*onehot.shape[:-1], 1)), onehot], axis=-1)
    start = jnp.zeros((*action.shape[:-1], 1, action_dim + 1)).at[..., 0].set(1.0)
    return jnp.concatenate([start, rows], axis=-2)


class MATNetwork:
    """The encoder, value head and decoder, with pure functions over their parameters.

    ``actor`` params ``{"encoder", "decoder"}``, ``critic`` params ``{"value"}`` (the value head).
    Observations given here already carry the agent id when the scheme appends one.
    """

    carry_size = 0
    needs_entities = False

    def __init__(self, options: MATNetworkConfig, inputs: NetworkInputs):
        if inputs.continuous:
            raise MarlaxError(
                "network.kind=mat decodes discrete actions one agent after another; this world's "
                "actions are continuous (use network.kind=mlp or mast with algo.name=ppo)"
            )
        self.inputs = inputs
        self.encoder = Encoder(options.dim, options.heads, options.blocks)
        self.value_head = ValueHead(options.dim)
        self.decoder = Decoder(options.dim, options.heads, options.blocks, inputs.action_dim)
        self.dim = options.dim

    @property
    def policy_class(self) -> type[Policy]:
        """The policy that acts with this network (:func:`marlax.networks.policy.build` asks)."""
        return MATPolicy

    def check_sharing(self, assignment: Assignment) -> None:
        """One transformer serves every agent: FuPS, with or without the agent id."""
        if assignment.num_sets != 1:
            raise MarlaxError(
                "network.kind=mat shares one transformer across all agents: use sharing.scheme=full "
                f"or full+id (this scheme has {assignment.num_sets} parameter sets)"
            )

    def init(self, key: jax.Array) -> dict[str, Params]:
        n, a = len(self.inputs.assignment.groups), self.inputs.action_dim
        keys = jax.random.split(key, 3)
        obs = jnp.zeros((n, self.inputs.obs_dim))
        z = jnp.zeros((n, self.dim))
        return {
            "actor": {
                "encoder": self.encoder.init(keys[0], obs),
                "decoder": self.decoder.init(keys[1], jnp.zeros((n, a + 1)), z),
            },
            "critic": {"value": self.value_head.init(keys[2], z)},
        }

    def encode(self, actor_params: Params, obs: jax.Array) -> jax.Array:
        """``obs [..., N, D] -> Z [..., N, d]``."""
        return self.encoder.apply(actor_params["encoder"], obs)

    def values(self, params: Params, obs: jax.Array) -> jax.Array:
        """Each agent's value ``[..., N]`` from its encoding."""
        return self.value_head.apply(params["critic"]["value"], self.encode(params["actor"], obs))

    def teacher_forced(self, actor_params: Params, obs: jax.Array, action: jax.Array) -> jax.Array:
        """Logits ``[..., N, A]`` of every agent given the earlier agents' ``action [..., N]``."""
        z = self.encode(actor_params, obs)
        return self.decoder.apply(actor_params["decoder"], shifted_actions(action, self.inputs.action_dim), z)

    def decode(
        self, actor_params: Params, obs: jax.Array, mask: jax.Array | None, noise: jax.Array | None
    ) -> tuple[jax.Array, jax.Array]:
        """Actions ``[..., N]`` chosen one agent after another, and the logits ``[..., N, A]`` each was
        chosen from: the masked argmax of ``logits + noise`` (Gumbel noise ``[..., N, A]``: a
        sample; None: the most likely action)."""
        n, a = obs.shape[-2], self.inputs.action_dim
        lead = obs.shape[:-2]
        z = self.encode(actor_params, obs)
        # The decoder's input so far, with one spare row so that agent i always writes row i + 1.
        start = jnp.zeros((*lead, n + 1, a + 1)).at[..., 0, 0].set(1.0)
        rows = jnp.arange(n + 1)[:, None]

        def agent(shifted: jax.Array, i: jax.Array) -> tuple[jax.Array, tuple[jax.Array, jax.Array]]:
            logits = self.decoder.apply(actor_params["decoder"], shifted[..., :n, :], z)
            row = jnp.take(logits, i, axis=-2)  # [..., A]
            m = None if mask is None else jnp.take(mask, i, axis=-2)
            score = masked_logits(row, m)
            if noise is not None:
                score = score + jnp.take(noise, i, axis=-2)
            action = jnp.argmax(score, axis=-1).astype(jnp.int32)
            code = jnp.concatenate([jnp.zeros((*lead, 1)), jax.nn.one_hot(action, a)], axis=-1)
            shifted = jnp.where(rows == i + 1, code[..., None, :], shifted)
            return shifted, (action, row)

        _, (action, logits) = jax.lax.scan(agent, start, jnp.arange(n))  # [N, ...], [N, ..., A]
        return jnp.moveaxis(action, 0, -1), jnp.moveaxis(logits, 0, -2)

    def actor(self, params, obs, carry, first, entities=None):
        """The logits along the greedy decoding without an action mask (see :meth:`MATPolicy.step`)."""
        logits = self.decode(params, obs, None, None)[1]
        return logits, jnp.zeros_like(logits), carry

    def actor_sequence(self, params, obs, carry, first, entities=None):
        out, log_std, _ = self.actor(params, obs, carry, first, entities)
        return out, log_std

    def critic(self, params, critic_in, entities=None):
        raise MarlaxError("MAT's values read the actor's encoder: use MATPolicy.values(params, obs)")


class MATPolicy(Policy):
    """The policy of a :class:`MATNetwork`: every entry point decodes the agents in order.

    What depends on the order: :meth:`step`, :meth:`action_params` and :meth:`apply` give each
    agent's logits given the most likely actions of the agents before it (with the action mask
    where one is given); :meth:`act` and :meth:`sample_step` sample agent by agent, each agent
    conditioned on the earlier agents' sampled actions; :meth:`evaluate_actions` scores given
    actions by teacher forcing. :meth:`value` alone (critic parameters only) is refused: the
    values read the encoder, which :meth:`values` takes from the whole parameters.
    """

    network: MATNetwork

    def value(
        self, critic_params: Params, critic_in: jax.Array, entities: Entities | None = None
    ) -> jax.Array:
        return self.network.critic(critic_params, critic_in, entities)

    def values(self, params: Params, critic_in: jax.Array, entities: Entities | None = None) -> jax.Array:
        """``critic_in [..., N, C]`` (the observations with the id, :meth:`critic_input`) -> ``[..., N]``."""
        return self.network.values(params, critic_in)

    def decode(
        self, actor_params: Params, obs: jax.Array, mask: jax.Array | None, noise: jax.Array | None
    ) -> tuple[jax.Array, jax.Array]:
        """Actions ``[..., N]`` and their logits ``[..., N, A]`` for a world's ``obs [..., N, D]``
        (:meth:`MATNetwork.decode`; ``noise`` None: greedy)."""
        return self.network.decode(actor_params, self.with_id(obs), mask, noise)

    def teacher_forced(self, actor_params: Params, obs: jax.Array, action: jax.Array) -> jax.Array:
        """Logits ``[..., N, A]`` of agent ``i`` given ``action[..., :i]``, for a world's ``obs``."""
        return self.network.teacher_forced(actor_params, self.with_id(obs), action)

    def sample_step(self, actor_params, obs, carry, first, mask, noise, entities=None):
        action, logits = self.decode(actor_params, obs, mask, noise)
        log_prob = self.log_prob_entropy(logits, jnp.zeros_like(logits), mask, action)[0]
        return action, log_prob, carry

    def evaluate_actions(self, actor_params, obs, mask, action, entities=None):
        logits = self.teacher_forced(actor_params, obs, action)
        return self.log_prob_entropy(logits, jnp.zeros_like(logits), mask, action)

    def act(self, actor_params, key, obs, mask, carry, first, greedy=False, entities=None):
        noise = None if greedy else self.sampling_noise(key, obs.shape[:-2])
        return self.decode(actor_params, obs, mask, noise)[0], carry

    def greedy(self, actor_params, obs, mask, entities=None):
        return self.decode(actor_params, obs, mask, None)[0]

    def apply(
        self, params, obs, mask=None, entities=None, carry=None, state=None, first=None
    ) -> PolicyOutput:
        """As :meth:`Policy.apply`; the distribution is each agent's given the earlier agents' most
        likely (available) actions, and the values come from the encoder."""
        lead = obs.shape[:-2]
        carry = self.initial_carry(lead) if carry is None else carry
        logits = self.decode(params["actor"], obs, mask, None)[1]
        value = self.values(params, self.critic_input(obs, state), entities)
        return PolicyOutput(self.distribution(logits, jnp.zeros_like(logits), mask), logits, value, carry)


def build(options: MATNetworkConfig, inputs: NetworkInputs) -> MATNetwork:
    """The network for ``inputs`` (discrete actions only)."""
    return MATNetwork(options, inputs)


NETWORKS.register(
    "mat",
    MATNetworkConfig,
    build,
    "Multi-Agent Transformer: encoder values, autoregressive decoder (algo.name=mat)",
)
