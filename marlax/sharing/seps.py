"""Selective parameter sharing (SePS): group agents by what an encoder learns of their dynamics.

Before reinforcement learning, a pre-training stage collects every agent's
transitions ``(o, a, r, o')`` and fits an encoder-decoder (Christianos et al.,
2021, section 3): the encoder sees only the one-hot agent id and gives the mean
and log-std of an ``m``-dimensional Gaussian; the decoder sees the agent's
observation, its one-hot action and a sample ``z`` and predicts the next
observation and the reward. Since the id reaches the decoder only through
``z``, agents with the same observation and reward dynamics get the same
encoding. k-means on the encoder means then gives the groups, which the
ordinary learner trains with as a fixed assignment (``sharing.scheme=seps``).

Layers, as the paper and its authors' code define them (``N`` agents, padded
observation size ``D``, padded action count ``A``):

* encoder: ``Linear(N, 64) - ReLU - Linear(64, 2m)`` -> mean ``[m]``, log-std ``[m]``;
* decoder: ``Linear(m + D + A, 64) - ReLU - Linear(64, 64) - ReLU - Linear(64, D + 1)``
  -> next observation ``[D]`` and reward ``[]``;
* loss per sample: summed squared error of the prediction plus ``kl_weight`` x
  ``KL(N(mean, std) || N(0, I))``, averaged over minibatches of ``batch_size``
  samples drawn from all agents' data; Adam, ``epochs`` passes over the data.

Where this departs from, or fills in for, the paper:

* ``m = 10`` by default (the authors' code; the paper says 5: ``seps.embedding_dim=5``).
* Heterogeneous agents are padded to ``D`` and ``A`` (the world's padding); a
  smaller agent's padding is zeros, which the decoder learns to predict.
* The encoder is applied once per minibatch to the ``N`` one-hot ids and its rows
  gathered per sample: a one-hot input times a matrix is a row of it, so this is
  the same function and gradient as encoding every sample's id, ``N`` rows
  instead of ``batch_size``.
* Samples that do not fill a last minibatch of an epoch are left out of it (a
  fresh shuffle each epoch, so none is left out every time).
* Pre-training data (``seps.data``): ``random`` samples each agent's actions
  uniformly from the actions its mask allows (the paper); ``shared`` lets all
  agents act with one shared network that the configured learner trains
  meanwhile (the authors' code: 5,000 A2C updates). The paper does not say how
  the number of clusters is chosen; the code uses the Davies-Bouldin index over
  ``K = 2..N-1``, which cannot score ``K = 1``: see :func:`cluster`.

This module holds what SePS is: its config, the encoder-decoder, the random
pre-training data (:func:`collect_random`), the fit (:func:`fit`), the clustering
(:func:`cluster`, on the host with scikit-learn) and the record a run keeps
(:func:`seed_record`, :func:`groups_of`). The stage that runs programs, collecting
data with the configured learner (``data=shared``), pre-training every seed in one
vmapped program and clustering, lives with the runner that calls it:
:mod:`marlax.experiment.seps` (``pretrain``, ``stage``, ``pretrain_and_cluster``).
"""

from __future__ import annotations

import collections
import dataclasses
from collections.abc import Sequence
from typing import Any, Literal

import distrax
import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct

from marlax.envs.core import Discrete, MultiAgentEnv
from marlax.envs.wrappers import VecEnv
from marlax.errors import MarlaxError
from marlax.fields import check, doc

HIDDEN = 64  # the width of every hidden layer of the encoder and decoder (paper and code)
DATA_MODES = ("random", "shared")
RESULT = "seps.json"  # the stage's record in a run directory


@dataclasses.dataclass(frozen=True)
class SePSConfig:
    """The pre-training stage and clustering of ``sharing.scheme=seps``."""

    data: Literal["random", "shared"] = doc(
        "random",
        "pre-training actions: random (uniform over each agent's actions) or shared (one shared "
        "network, trained by algo meanwhile, as the authors' code)",
    )
    pretrain_steps: int = doc(
        8_000, "environment steps of pre-training data per seed (shared: algo updates x algo.batch_steps)"
    )
    num_envs: int = doc(8, "environment copies collecting pre-training data")
    embedding_dim: int = doc(10, "m, the size of the agent encoding (authors' code 10, paper 5)")
    k: int = doc(0, "number of parameter sets; 0 chooses it (Davies-Bouldin index, one-group rule)")
    kl_weight: float = doc(1e-4, "weight of the KL term of the encoder-decoder loss")
    lr: float = doc(3e-4, "Adam learning rate of the encoder-decoder")
    batch_size: int = doc(128, "samples per minibatch, drawn from all agents' data")
    epochs: int = doc(10, "passes over the pre-training data")
    one_group_ratio: float = doc(
        1.0, "K = 1 when no two agents' encoder means lie farther apart than this many posterior stds"
    )
    seed_offset: int = doc(7_919, "seed s pre-trains with PRNGKey(train.seed + s + seed_offset)")

    def __post_init__(self) -> None:
        check(
            self.data in DATA_MODES,
            f"seps.data must be one of {', '.join(DATA_MODES)}, got {self.data!r}",
        )
        check(self.pretrain_steps >= 1, f"seps.pretrain_steps must be >= 1, got {self.pretrain_steps}")
        check(self.num_envs >= 1, f"seps.num_envs must be >= 1, got {self.num_envs}")
        check(self.embedding_dim >= 1, f"seps.embedding_dim must be >= 1, got {self.embedding_dim}")
        check(self.k >= 0, f"seps.k must be >= 0 (0: chosen automatically), got {self.k}")
        check(self.kl_weight >= 0, f"seps.kl_weight must be >= 0, got {self.kl_weight}")
        check(self.lr > 0, f"seps.lr must be > 0, got {self.lr}")
        check(self.batch_size >= 1, f"seps.batch_size must be >= 1, got {self.batch_size}")
        check(self.epochs >= 1, f"seps.epochs must be >= 1, got {self.epochs}")
        check(self.one_group_ratio >= 0, f"seps.one_group_ratio must be >= 0, got {self.one_group_ratio}")
        check(self.seed_offset >= 0, f"seps.seed_offset must be >= 0, got {self.seed_offset}")

    @property
    def steps_per_env(self) -> int:
        """Steps each collecting copy takes in ``random`` mode (at least ``pretrain_steps`` in all)."""
        return -(-self.pretrain_steps // self.num_envs)


class Encoder(nn.Module):
    """One-hot agent id ``[..., N]`` -> mean ``[..., m]`` and log-std ``[..., m]``."""

    embedding_dim: int

    @nn.compact
    def __call__(self, ids: jax.Array) -> tuple[jax.Array, jax.Array]:
        x = nn.relu(nn.Dense(HIDDEN)(ids))
        out = nn.Dense(2 * self.embedding_dim)(x)
        return out[..., : self.embedding_dim], out[..., self.embedding_dim :]


class Decoder(nn.Module):
    """``(z [..., m], obs [..., D], one-hot action [..., A])`` -> next obs ``[..., D]``, reward ``[...]``."""

    obs_dim: int

    @nn.compact
    def __call__(self, z: jax.Array, obs: jax.Array, action: jax.Array) -> tuple[jax.Array, jax.Array]:
        x = jnp.concatenate([z, obs, action], axis=-1)
        x = nn.relu(nn.Dense(HIDDEN)(x))
        x = nn.relu(nn.Dense(HIDDEN)(x))
        out = nn.Dense(self.obs_dim + 1)(x)
        return out[..., : self.obs_dim], out[..., self.obs_dim]


@struct.dataclass
class Transitions:
    """Every agent's transitions, flattened to ``M`` samples.

    Attributes:
        agent: ``[M]`` int32 agent index.
        obs: ``[M, D]`` observation.
        action: ``[M]`` int32 action.
        reward: ``[M]`` reward.
        next_obs: ``[M, D]`` next observation (the episode's last one where it ended).
    """

    agent: jax.Array
    obs: jax.Array
    action: jax.Array
    reward: jax.Array
    next_obs: jax.Array

    @property
    def size(self) -> int:
        return self.agent.shape[0]


@struct.dataclass
class Encoding:
    """What pre-training learned: encoder means and stds ``[N, m]``, mean loss per epoch ``[epochs]``."""

    means: jax.Array
    stds: jax.Array
    losses: jax.Array


def check_world(env: MultiAgentEnv, options: SePSConfig) -> None:
    """Raise :class:`MarlaxError` unless SePS can run on ``env`` with ``options``."""
    if not all(isinstance(s, Discrete) for s in env.spec.action_spaces):
        raise MarlaxError(
            "sharing.scheme=seps needs discrete action spaces (the decoder reads one-hot actions); "
            f"{env.spec.name} has continuous ones"
        )
    if options.k > env.spec.num_agents:
        raise MarlaxError(f"seps.k is {options.k} but {env.spec.name} has only {env.spec.num_agents} agents")


def flatten(obs: jax.Array, action: jax.Array, reward: jax.Array, next_obs: jax.Array) -> Transitions:
    """``[..., N, ...]`` arrays (any leading axes) -> :class:`Transitions` of every agent's samples."""
    n, d = obs.shape[-2:]
    agent = jnp.broadcast_to(jnp.arange(n, dtype=jnp.int32), action.shape)
    return Transitions(
        agent=agent.reshape(-1),
        obs=obs.reshape(-1, d),
        action=action.reshape(-1).astype(jnp.int32),
        reward=reward.reshape(-1).astype(jnp.float32),
        next_obs=next_obs.reshape(-1, d),
    )


def collect_random(
    env: MultiAgentEnv, options: SePSConfig, key: jax.Array, seed_axis: str | None = None
) -> Transitions:
    """``num_envs x steps_per_env`` steps with uniformly random allowed actions (pure).

    Each agent's action is drawn uniformly from the actions ``env.action_mask`` allows
    at that step (its own action space, and any state-dependent mask). ``seed_axis``:
    the ``vmap`` axis of seeds this runs under, over which the copies agree on resets.
    """
    vec = VecEnv(env, options.num_envs, sync_axis=seed_axis)
    reset_key, key = jax.random.split(key)
    obs, state = vec.reset(reset_key)

    def step(carry, step_key):
        obs, state = carry
        act_key, env_key = jax.random.split(step_key)
        mask = vec.action_mask(state)  # [E, N, A]
        action = jax.random.categorical(act_key, jnp.where(mask, 0.0, -jnp.inf)).astype(jnp.int32)
        next_obs, state, reward, _, _, info = vec.step(env_key, state, action)
        return (next_obs, state), (obs, action, reward, info["final_obs"])

    keys = jax.random.split(key, options.steps_per_env)
    _, (obs, action, reward, next_obs) = jax.lax.scan(step, (obs, state), keys)  # [T, E, N, ...]
    return flatten(obs, action, reward, next_obs)


def fit(
    transitions: Transitions, num_agents: int, action_dim: int, options: SePSConfig, key: jax.Array
) -> Encoding:
    """Train the encoder-decoder on ``transitions`` (pure); returns the encoder's means and stds."""
    obs_dim = transitions.obs.shape[-1]
    encoder, decoder = Encoder(options.embedding_dim), Decoder(obs_dim)
    ids = jnp.eye(num_agents)
    enc_key, dec_key, key = jax.random.split(key, 3)
    m = options.embedding_dim
    params = {
        "encoder": encoder.init(enc_key, ids),
        "decoder": decoder.init(dec_key, jnp.zeros((m,)), jnp.zeros((obs_dim,)), jnp.zeros((action_dim,))),
    }
    tx = optax.adam(options.lr)
    prior = distrax.MultivariateNormalDiag(jnp.zeros((m,)), jnp.ones((m,)))
    batch = min(options.batch_size, transitions.size)
    num_batches = transitions.size // batch

    def loss_fn(params, sample: Transitions, noise_key):
        mean, log_std = encoder.apply(params["encoder"], ids)  # [N, m]: every id at once
        posterior = distrax.MultivariateNormalDiag(mean[sample.agent], jnp.exp(log_std[sample.agent]))
        z = posterior.sample(seed=noise_key)  # reparameterised: [B, m]
        action = jax.nn.one_hot(sample.action, action_dim)
        next_obs, reward = decoder.apply(params["decoder"], z, sample.obs, action)
        error = jnp.sum((next_obs - sample.next_obs) ** 2, axis=-1) + (reward - sample.reward) ** 2
        kl = posterior.kl_divergence(prior)  # [B]
        return jnp.mean(error + options.kl_weight * kl)

    grad_fn = jax.value_and_grad(loss_fn)

    def minibatch(carry, inputs):
        params, opt_state = carry
        index, noise_key = inputs
        sample = jax.tree_util.tree_map(lambda x: x[index], transitions)
        loss, grads = grad_fn(params, sample, noise_key)
        updates, opt_state = tx.update(grads, opt_state, params)
        return (optax.apply_updates(params, updates), opt_state), loss

    def epoch(carry, epoch_key):
        perm_key, noise_key = jax.random.split(epoch_key)
        order = jax.random.permutation(perm_key, transitions.size)[: num_batches * batch]
        inputs = (order.reshape(num_batches, batch), jax.random.split(noise_key, num_batches))
        carry, losses = jax.lax.scan(minibatch, carry, inputs)
        return carry, losses.mean()

    (params, _), losses = jax.lax.scan(
        epoch, (params, tx.init(params)), jax.random.split(key, options.epochs)
    )
    mean, log_std = encoder.apply(params["encoder"], ids)
    return Encoding(mean, jnp.exp(log_std), losses)


@dataclasses.dataclass(frozen=True)
class Clustering:
    """The groups k-means found on one seed's encoder means.

    Attributes:
        groups: ``[N]`` group of each agent, ``0..K-1`` in order of first appearance.
        k: K, the number of groups.
        db_scores: Davies-Bouldin index per candidate K (lower is better); empty when K was given.
        spread: the largest distance between two agents' encoder means.
        std: the mean posterior std of the encodings.
        one_group: whether the one-group rule chose K = 1.
    """

    groups: tuple[int, ...]
    k: int
    db_scores: dict[int, float]
    spread: float
    std: float
    one_group: bool


def cluster(
    means: np.ndarray, stds: np.ndarray, k: int = 0, one_group_ratio: float = 1.0, seed: int = 0
) -> Clustering:
    """k-means (k-means++ initialisation, 10 restarts, scikit-learn) on ``means [N, m]``.

    ``k > 0`` is used as given. With ``k = 0`` it is chosen:

    * the one-group rule first: if no two agents' means are farther apart than
      ``one_group_ratio`` times the mean posterior std (``stds [N, m]``), the
      encodings overlap (a sample of one agent's could as well be another's, so the
      decoder cannot tell them apart) and K = 1. The Davies-Bouldin index cannot
      score K = 1, and k-means always splits, so the decision needs a scale of its
      own; the posterior std is the encoder's own: an agent the decoder needs to
      identify gets a narrow encoding, and an uninformative id keeps the prior's
      width (the KL term pulls it towards N(0, I)).
    * otherwise the Davies-Bouldin index (``sklearn.metrics.davies_bouldin_score``)
      over K = 2..N-1, as the authors' code does; lowest wins, ties to the smaller K;
      with N = 2 it is K = 2 (the index needs K < N). k-means clusters the means, but
      the index scores each agent's encoding by ``2m`` points, ``mean +- std`` along
      every axis, carrying the agent's label. The authors' code scores the means
      alone; there a cluster of one agent has zero spread, so splitting a group into
      single agents costs the index nothing and it prefers doing so whenever a group
      has two members (BPS with colours (2, 2) chose K = 3 although the two groups'
      means lay 0.3% of their distance apart). With the points, a cluster of one
      agent is as wide as its encoding, and splitting agents whose encodings overlap
      scores badly.
    """
    from sklearn.cluster import KMeans
    from sklearn.metrics import davies_bouldin_score

    means = np.asarray(means, np.float64)
    n = means.shape[0]
    diffs = means[:, None, :] - means[None, :, :]
    spread = float(np.sqrt((diffs**2).sum(-1)).max())
    std = float(np.mean(stds))

    def labels_for(count: int) -> np.ndarray:
        if count == 1:
            return np.zeros(n, np.int64)
        if count == n:
            return np.arange(n)
        return KMeans(count, init="k-means++", n_init=10, random_state=seed).fit(means).labels_

    if k:
        return Clustering(_compact(labels_for(k)), len(set(labels_for(k))), {}, spread, std, False)
    if n == 1 or spread <= one_group_ratio * std:
        return Clustering((0,) * n, 1, {}, spread, std, n > 1)
    if n == 2:
        return Clustering((0, 1), 2, {}, spread, std, False)
    points = sigma_points(means, np.asarray(stds, np.float64))  # [N, 2m, m]
    scores, labels = {}, {}
    for count in range(2, n):
        labels[count] = labels_for(count)
        if len(set(labels[count])) < 2:  # identical means: k-means found fewer clusters
            continue
        point_labels = np.repeat(labels[count], points.shape[1])
        scores[count] = float(davies_bouldin_score(points.reshape(-1, means.shape[1]), point_labels))
    best = min(scores, key=lambda c: (scores[c], c))
    groups = _compact(labels[best])
    return Clustering(groups, max(groups) + 1, scores, spread, std, False)


def sigma_points(means: np.ndarray, stds: np.ndarray) -> np.ndarray:
    """``[N, 2m, m]``: each agent's ``mean +- std`` along each of the ``m`` axes of its encoding."""
    m = means.shape[1]
    offsets = np.concatenate([np.eye(m), -np.eye(m)])  # [2m, m]
    return means[:, None, :] + offsets[None] * stds[:, None, :]


def _compact(labels: Sequence[int]) -> tuple[int, ...]:
    order: dict[int, int] = {}
    return tuple(order.setdefault(int(x), len(order)) for x in labels)


def adjusted_rand(groups: Sequence[int], agent_types: Sequence[int]) -> float:
    """Adjusted Rand index of ``groups`` against the world's ground truth (1.0: the same partition)."""
    from sklearn.metrics import adjusted_rand_score

    return float(adjusted_rand_score(list(agent_types), list(groups)))


def consensus(per_seed: Sequence[Sequence[int]]) -> tuple[tuple[int, ...], int, int]:
    """The assignment most seeds found (ties: the lowest seed's), the index of the first seed
    that found it and how many seeds agree. Groups are compared after relabelling in order of
    first appearance, so the same partition with other labels counts as the same."""
    canonical = [_compact(g) for g in per_seed]
    counts = collections.Counter(canonical)
    best = max(range(len(canonical)), key=lambda s: (counts[canonical[s]], -s))
    return canonical[best], best, counts[canonical[best]]


def gradient_steps(env: MultiAgentEnv, options: SePSConfig, config: Any = None) -> int:
    """Encoder-decoder gradient steps of one seed's pre-training."""
    samples = env_steps(options, config) * env.spec.num_agents
    return options.epochs * max(1, samples // options.batch_size)


def env_steps(options: SePSConfig, config: Any = None) -> int:
    """Environment steps of one seed's pre-training data (``random``: rounded up to whole
    steps of every copy; ``shared``: whole learner updates, at least one)."""
    if options.data == "shared":
        batch = config.algo.batch_steps
        return max(1, options.pretrain_steps // batch) * max(1, batch // options.num_envs) * options.num_envs
    return options.steps_per_env * options.num_envs


def seed_record(env: MultiAgentEnv, options: SePSConfig, encoding: Encoding, seed: int) -> dict[str, Any]:
    """One seed's record: encoder means and stds ``[N, m]``, loss per epoch, the Davies-Bouldin
    scores, the chosen K, the groups and their adjusted Rand index against ``agent_types``."""
    result = cluster(
        np.asarray(encoding.means), np.asarray(encoding.stds), options.k, options.one_group_ratio, seed
    )
    return {
        "seed": seed,
        "groups": list(result.groups),
        "k": result.k,
        "db_scores": {str(c): round(v, 6) for c, v in result.db_scores.items()},
        "one_group": result.one_group,
        "spread": result.spread,
        "mean_std": result.std,
        "ari": adjusted_rand(result.groups, env.spec.agent_types),
        "encoder_means": np.asarray(encoding.means).round(6).tolist(),
        "encoder_stds": np.asarray(encoding.stds).round(6).tolist(),
        "losses": np.asarray(encoding.losses).round(6).tolist(),
    }


def groups_of(record: dict[str, Any], num_agents: int) -> tuple[int, ...]:
    """The assignment a ``seps.json`` record trains with, checked against the world's agent count."""
    groups = record.get("groups")
    if not isinstance(groups, list) or len(groups) != num_agents:
        raise MarlaxError(f"{RESULT} does not hold an assignment of {num_agents} agents")
    return _compact(groups)


__all__ = [
    "Clustering",
    "Decoder",
    "Encoder",
    "Encoding",
    "SePSConfig",
    "Transitions",
    "adjusted_rand",
    "cluster",
    "collect_random",
    "consensus",
    "fit",
    "groups_of",
    "seed_record",
]
