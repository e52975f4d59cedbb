"""On-policy actor-critic learners: PPO and A2C, with independent or centralised critics.

One implementation serves four algorithms, registered as two learners
(``algo.name``) with a critic flag:

* ``ppo`` (:class:`PPOConfig`): clipped surrogate objective, GAE(lambda),
  ``update_epochs`` passes over ``num_minibatches`` minibatches, clipped value
  loss (as in the PPO and MAPPO papers and JaxMARL's IPPO).
* ``a2c`` (:class:`A2CConfig`): the A2C of the SePS paper: n-step returns
  (``num_steps`` = n, i.e. GAE with lambda = 1 over the rollout), one gradient
  step per batch, entropy regularisation, Adam. Its section has no PPO fields.
* ``critic="independent"``: each agent's critic sees its own observation
  (IPPO / IA2C); ``critic="centralised"``: it sees the global state and a
  one-hot agent id (MAPPO / MAA2C).

Both bootstrap on truncation (from ``V(final observation)``) and not on
termination.

Loss reduction over agents (``agent_loss``): ``mean`` (the default) averages
every term over steps and agents; ``sum`` averages over steps and sums over
agents, as the SePS authors' A2C does (each agent's loss is a mean over its
samples; the agents' losses are added before one gradient step), so the
gradient grows with ``N``. ``value_loss``: ``half_squared`` (the default,
``0.5 * (V - target) ** 2``, clipped in PPO) or ``squared`` (the plain squared
error of the SePS authors' code, clipped alike in PPO).

The whole training state is one :class:`ActorCriticState`; ``init`` and
``update_chunk`` are pure and can be ``jit``-ed and ``vmap``-ped over seeds.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, Literal

import jax
import jax.numpy as jnp
import optax
from flax import struct
from jax.flatten_util import ravel_pytree

from marlax import backend
from marlax.algos.base import Placement, scan_updates
from marlax.envs.core import Box, Entities, MultiAgentEnv
from marlax.envs.wrappers import EpisodeStats, VecEnv
from marlax.fields import check, doc
from marlax.networks.policy import Policy, from_config
from marlax.registry import LEARNERS


@dataclasses.dataclass(frozen=True)
class ActorCriticConfig:
    """Fields both actor-critic learners have."""

    name: str = doc("", "learner (see `marlax train --help` for every learner's section)")
    critic: Literal["independent", "centralised"] = doc(
        "independent", "critic input: each agent's observation (IPPO/IA2C) or the global state (MAPPO/MAA2C)"
    )
    num_envs: int = doc(16, "parallel environments per seed")
    num_steps: int = doc(128, "steps per environment per update (the n of A2C's n-step returns)")
    lr: float = doc(2.5e-4, "Adam learning rate")
    adam_eps: float = doc(1e-5, "Adam epsilon")
    anneal_lr: bool = doc(True, "anneal the learning rate linearly to zero over training")
    gamma: float = doc(0.99, "discount factor")
    ent_coef: float = doc(0.01, "entropy bonus coefficient")
    vf_coef: float = doc(0.5, "value loss coefficient")
    max_grad_norm: float = doc(0.5, "global gradient-norm clip")
    normalize_values: bool = doc(False, "learn values of running-normalised returns (MAPPO's value norm)")
    agent_loss: Literal["mean", "sum"] = doc(
        "mean", "reduce each loss term over agents by its mean, or its sum (the SePS authors' A2C)"
    )
    value_loss: Literal["half_squared", "squared"] = doc(
        "half_squared", "value loss 0.5 * (V - target)^2, or the plain squared error (the SePS authors' A2C)"
    )

    def __post_init__(self) -> None:
        check(self.num_envs >= 1, f"algo.num_envs must be >= 1, got {self.num_envs}")
        check(self.num_steps >= 1, f"algo.num_steps must be >= 1, got {self.num_steps}")
        check(self.lr > 0, f"algo.lr must be > 0, got {self.lr}")
        check(self.adam_eps > 0, f"algo.adam_eps must be > 0, got {self.adam_eps}")
        check(0.0 <= self.gamma <= 1.0, f"algo.gamma must be in [0, 1], got {self.gamma}")
        check(self.ent_coef >= 0, f"algo.ent_coef must be >= 0, got {self.ent_coef}")
        check(self.vf_coef >= 0, f"algo.vf_coef must be >= 0, got {self.vf_coef}")
        check(self.max_grad_norm > 0, f"algo.max_grad_norm must be > 0, got {self.max_grad_norm}")

    @property
    def batch_steps(self) -> int:
        """Environment steps collected per update (``num_envs * num_steps``)."""
        return self.num_envs * self.num_steps

    @property
    def lam(self) -> float:
        """The lambda of the advantage estimate."""
        return 1.0

    @property
    def epochs(self) -> int:
        """Passes over each batch."""
        return 1

    @property
    def minibatches(self) -> int:
        """Minibatches per pass."""
        return 1

    def check_with(self, config: Any) -> None:
        """A recurrent actor trained through time needs whole environments per minibatch."""
        check(
            not config.sequence_minibatches or self.num_envs % self.minibatches == 0,
            f"a recurrent actor (network.actor_gru) learns from whole rollouts: algo.num_envs "
            f"({self.num_envs}) must be divisible by algo.num_minibatches ({self.minibatches})",
        )

    def splits_over(self, shards: int, config: Any) -> bool:
        """Whether every shard can take ``num_envs / shards`` environments and whole minibatches."""
        local = self.num_envs // shards
        units = local if config.sequence_minibatches else local * self.num_steps  # minibatch units
        return self.num_envs % shards == 0 and units % self.minibatches == 0


@dataclasses.dataclass(frozen=True)
class PPOConfig(ActorCriticConfig):
    """PPO: clipped surrogate objective, GAE, several epochs of minibatches."""

    name: str = doc("ppo", "learner (see `marlax train --help` for every learner's section)")
    gae_lambda: float = doc(0.95, "GAE lambda")
    clip_eps: float = doc(0.2, "ratio clipping epsilon (also clips the value update)")
    update_epochs: int = doc(4, "epochs over each batch")
    num_minibatches: int = doc(4, "minibatches per epoch")
    normalize_advantages: bool = doc(True, "standardise advantages within each minibatch")

    def __post_init__(self) -> None:
        super().__post_init__()
        check(0.0 <= self.gae_lambda <= 1.0, f"algo.gae_lambda must be in [0, 1], got {self.gae_lambda}")
        check(self.clip_eps > 0, f"algo.clip_eps must be > 0, got {self.clip_eps}")
        check(self.update_epochs >= 1, f"algo.update_epochs must be >= 1, got {self.update_epochs}")
        check(self.num_minibatches >= 1, f"algo.num_minibatches must be >= 1, got {self.num_minibatches}")
        check(
            (self.num_envs * self.num_steps) % self.num_minibatches == 0,
            f"algo.num_envs * algo.num_steps ({self.num_envs * self.num_steps}) must be divisible by "
            f"algo.num_minibatches ({self.num_minibatches})",
        )

    @property
    def lam(self) -> float:
        return self.gae_lambda

    @property
    def epochs(self) -> int:
        return self.update_epochs

    @property
    def minibatches(self) -> int:
        return self.num_minibatches


@dataclasses.dataclass(frozen=True)
class A2CConfig(ActorCriticConfig):
    """A2C: n-step returns (GAE with lambda = 1), one gradient step per batch."""

    name: str = doc("a2c", "learner (see `marlax train --help` for every learner's section)")


def random_permutation(key: jax.Array, n: int) -> jax.Array:
    """A random permutation of ``0..n-1`` ``[n]`` int32 from one sort of 32-bit words.

    Each word holds random bits above the index (``ceil(log2 n)`` low bits), so
    sorting the words shuffles the indices. XLA:CPU sorts one unsigned integer
    operand several times faster than the key-value sort of ``argsort`` (2048
    elements: 0.10 ms against 0.85 ms); indices whose random bits tie keep their
    order, which for ``n = 2048`` (21 random bits) concerns one pair per shuffle
    on average. Other backends, where that was not measured, use
    ``jax.random.permutation``.
    """
    if not backend.on_cpu():
        return jax.random.permutation(key, n).astype(jnp.int32)
    index_bits = max(1, (n - 1).bit_length())
    if index_bits > 24:
        raise ValueError(f"random_permutation: n = {n} needs more than 24 index bits")
    low = jnp.uint32((1 << index_bits) - 1)
    words = (jax.random.bits(key, (n,), jnp.uint32) & ~low) | jnp.arange(n, dtype=jnp.uint32)
    return (jnp.sort(words) & low).astype(jnp.int32)


def reduce_agents(x: jax.Array, how: str) -> jax.Array:
    """A loss term ``[..., N]`` to a scalar: its mean (``how="mean"``), or the mean over the leading
    (step) axes of each agent summed over the agents (``"sum"``)."""
    if how == "sum":
        return x.mean(axis=tuple(range(x.ndim - 1))).sum()
    return x.mean()


@struct.dataclass
class ValueNorm:
    """Running mean and variance of value targets (exact, count-weighted)."""

    mean: jax.Array
    var: jax.Array
    count: jax.Array

    @classmethod
    def create(cls) -> ValueNorm:
        return cls(jnp.zeros(()), jnp.ones(()), jnp.full((), 1e-4))

    def update(self, x: jax.Array, axis: str | None = None) -> ValueNorm:
        batch_mean, batch_sq, n = jnp.mean(x), jnp.mean(x**2), x.size
        if axis is not None:  # statistics of the whole batch across data-parallel shards
            batch_mean, batch_sq = jax.lax.pmean((batch_mean, batch_sq), axis)
            n = n * jax.lax.psum(1, axis)
        batch_var = batch_sq - batch_mean**2
        delta = batch_mean - self.mean
        total = self.count + n
        mean = self.mean + delta * n / total
        m2 = self.var * self.count + batch_var * n + delta**2 * self.count * n / total
        return ValueNorm(mean, m2 / total, total)

    def normalize(self, x: jax.Array) -> jax.Array:
        return (x - self.mean) / jnp.sqrt(self.var + 1e-8)

    def denormalize(self, x: jax.Array) -> jax.Array:
        return x * jnp.sqrt(self.var + 1e-8) + self.mean


@struct.dataclass
class ActorCriticState:
    """Everything training needs; checkpointing it is resuming it.

    Attributes:
        params: ``{"actor": [K, ...], "critic": [K, ...]}``.
        opt_state: optax state of the joint parameters.
        env_state: batched environment state ``[E, ...]``.
        obs: current observations ``[E, N, D]``.
        value_norm: running statistics of value targets.
        key: PRNG key.
        update: number of updates done ``[]``.
        carry: the actor's recurrent state ``[E, N, H]``; None for a feed-forward actor
            (checkpoints cannot hold empty arrays).
        first: ``[E]`` bool, True where ``obs`` opens an episode.
    """

    params: Any
    opt_state: Any
    env_state: Any
    obs: jax.Array
    value_norm: ValueNorm
    key: jax.Array
    update: jax.Array
    carry: jax.Array
    first: jax.Array


@struct.dataclass
class Batch:
    """One rollout, time-major: ``[T, E, N, ...]`` (flags ``[T, E]``)."""

    obs: jax.Array
    critic_in: jax.Array
    mask: jax.Array
    action: jax.Array
    log_prob: jax.Array
    value: jax.Array
    reward: jax.Array
    terminated: jax.Array
    truncated: jax.Array
    final_critic_in: jax.Array
    episode_return: jax.Array
    episode_end: jax.Array
    first: jax.Array
    carry: jax.Array  # [T, E, N, H]: the actor state each step started from (H = 0 when feed-forward)
    entities: Entities | None = None  # [T, E, ...] for networks that read the world's entities
    final_entities: Entities | None = None


@struct.dataclass
class Sample:
    """What the loss needs of each step: ``[M, N, ...]`` in a minibatch of steps, or
    ``[T, M, N, ...]`` in a minibatch of whole rollouts (recurrent actor).

    ``critic_in`` is None for an independent critic, which reads ``obs``;
    ``entities`` is None unless the network reads the world's entities;
    ``first`` (``[T, M]``, or ``[M]`` with ``carry``) is None for a feed-forward
    actor; ``carry`` (``[M, N, H]``) is the stored actor state of each step when a
    recurrent actor learns one step at a time (``network.gru_bptt = false``).
    """

    obs: jax.Array
    critic_in: jax.Array | None
    mask: jax.Array
    action: jax.Array
    log_prob: jax.Array
    value: jax.Array
    advantage: jax.Array
    target: jax.Array
    first: jax.Array | None = None
    carry: jax.Array | None = None
    entities: Entities | None = None


METRICS = ("policy_loss", "value_loss", "entropy", "approx_kl", "grad_norm")


@dataclasses.dataclass
class ActorCritic:
    """Pure ``init`` and ``update_chunk`` for one seed (vmap over seeds outside); a
    :class:`~marlax.algos.base.Learner`."""

    config: Any
    env: MultiAgentEnv
    policy: Policy
    vec: VecEnv
    tx: optax.GradientTransformation
    chunk_updates: int
    data_axis: str | None = None
    data_shards: int = 1
    metric_names: tuple[str, ...] = (*METRICS, "episode_return", "episodes", "reward", "env_steps")
    finite_metrics: tuple[str, ...] = ("policy_loss", "value_loss", "entropy", "grad_norm")

    @property
    def algo(self) -> ActorCriticConfig:
        return self.config.algo

    @property
    def centralised(self) -> bool:
        return self.policy.centralised

    @property
    def ppo(self) -> bool:
        return isinstance(self.algo, PPOConfig)

    def _local(self, key: jax.Array) -> jax.Array:
        """A key of this data-parallel shard's own (the key itself when not data-parallel)."""
        return key if self.data_axis is None else jax.random.fold_in(key, jax.lax.axis_index(self.data_axis))

    def _mean(self, tree: Any) -> Any:
        """Mean of a float pytree over data-parallel shards (identity when not data-parallel).

        The leaves travel as one flat vector: one all-reduce instead of one per
        leaf, which on host devices costs a rendezvous each (measured: a
        gradient step's communication fell from about 0.4 to 0.2 ms).
        """
        if self.data_axis is None:
            return tree
        flat, unravel = ravel_pytree(tree)
        return unravel(jax.lax.pmean(flat, self.data_axis))

    def init(self, key: jax.Array) -> ActorCriticState:
        """Fresh parameters, optimiser and environments for one seed (this shard's environments)."""
        param_key, env_key, key = jax.random.split(key, 3)
        params = self.policy.init(param_key)
        obs, env_state = self.vec.reset(self._local(env_key))
        num_envs = obs.shape[0]
        return ActorCriticState(
            params,
            self.tx.init(params),
            env_state,
            obs,
            ValueNorm.create(),
            key,
            jnp.zeros((), jnp.int32),
            self.policy.initial_carry((num_envs,)) if self.policy.recurrent else None,
            jnp.ones((num_envs,), bool),
        )

    def update_chunk(
        self, runner: ActorCriticState, active: jax.Array | None = None
    ) -> tuple[ActorCriticState, dict[str, jax.Array]]:
        """``chunk_updates`` updates in one ``lax.scan`` (see :func:`~marlax.algos.base.scan_updates`)."""
        return scan_updates(self.update, runner, active, self.chunk_updates)

    def _values(
        self, params: Any, critic_in: jax.Array, norm: ValueNorm, entities: Entities | None = None
    ) -> jax.Array:
        raw = self.policy.values(params, critic_in, entities)
        return norm.denormalize(raw) if self.algo.normalize_values else raw

    def _carry(self, runner: ActorCriticState) -> jax.Array:
        """The actor state ``[E, N, H]`` (an empty ``H = 0`` one for a feed-forward actor)."""
        if runner.carry is not None:
            return runner.carry
        return self.policy.initial_carry((runner.obs.shape[0],))

    def _entities(self, env_state: Any) -> Entities | None:
        return self.vec.entities(env_state) if self.policy.needs_entities else None

    def rollout(self, runner: ActorCriticState, key: jax.Array) -> tuple[ActorCriticState, Batch]:
        """Collect ``num_steps`` steps from the environments, sampling with ``key``."""
        params = runner.params
        space = self.env.spec.action_spaces[0]
        policy = self.policy

        def step(carry, inputs):
            obs, env_state, actor_carry, first = carry
            noise, step_key = inputs
            mask = self.vec.action_mask(env_state)
            entities = self._entities(env_state)
            cin = policy.critic_input(obs, self.vec.global_state(env_state))
            start_carry = actor_carry
            action, log_prob, actor_carry = policy.sample_step(
                params["actor"], obs, actor_carry, first, mask, noise, entities
            )
            env_action = jnp.clip(action, space.low, space.high) if isinstance(space, Box) else action
            next_obs, env_state, reward, terminated, truncated, info = self.vec.step(
                step_key, env_state, env_action
            )
            final_cin = policy.critic_input(info["final_obs"], info["final_global_state"])
            transition = Batch(
                obs,
                cin,
                mask,
                action,
                log_prob,
                jnp.zeros(reward.shape),  # value: filled in below, for all steps at once
                reward,
                terminated,
                truncated,
                final_cin,
                info["episode_return"].sum(-1),
                info["episode_end"],
                first,
                start_carry,
                entities,
                info.get("final_entities"),
            )
            next_first = jnp.logical_or(terminated, truncated)  # auto-reset: next_obs opens an episode
            return (next_obs, env_state, actor_carry, next_first), transition

        # Every step's random numbers, drawn before the loop (see Policy.sampling_noise).
        steps = self.algo.num_steps
        noise_key, env_key = jax.random.split(key)
        noise = policy.sampling_noise(noise_key, (steps, runner.obs.shape[0]))  # [T, E, N, A]
        start = (runner.obs, runner.env_state, self._carry(runner), runner.first)
        (obs, env_state, actor_carry, first), batch = jax.lax.scan(
            step, start, (noise, jax.random.split(env_key, steps))
        )
        actor_carry = actor_carry if policy.recurrent else None
        # The critic does not act, so its values of the whole rollout come from one batched call
        # (one large matmul per layer) instead of T small ones inside the loop.
        values = self._values(params, batch.critic_in, runner.value_norm, batch.entities)
        batch = batch.replace(value=values)
        return runner.replace(obs=obs, env_state=env_state, carry=actor_carry, first=first), batch

    def advantages(self, runner: ActorCriticState, batch: Batch) -> tuple[jax.Array, jax.Array]:
        """GAE advantages and value targets ``[T, E, N]``, bootstrapping on truncation only."""
        algo = self.algo
        lam = algo.lam
        last_cin = self.policy.critic_input(runner.obs, self.vec.global_state(runner.env_state))
        params = runner.params
        last_value = self._values(params, last_cin, runner.value_norm, self._entities(runner.env_state))
        final_value = self._values(params, batch.final_critic_in, runner.value_norm, batch.final_entities)
        next_value = jnp.concatenate([batch.value[1:], last_value[None]], axis=0)
        done = jnp.logical_or(batch.terminated, batch.truncated)[..., None]
        bootstrap = jnp.where(batch.terminated[..., None], 0.0, final_value)
        next_value = jnp.where(done, bootstrap, next_value)
        delta = batch.reward + algo.gamma * next_value - batch.value

        def backward(gae, inputs):
            delta_t, done_t = inputs
            gae = delta_t + algo.gamma * lam * (1.0 - done_t) * gae
            return gae, gae

        _, adv = jax.lax.scan(
            backward, jnp.zeros_like(last_value), (delta, done.astype(jnp.float32)), reverse=True
        )
        return adv, adv + batch.value

    def value_error(self, error: jax.Array) -> jax.Array:
        """The value loss of each error ``V - target`` before ``algo.value_loss``'s scale: its square."""
        return error**2

    def loss(self, params, norm: ValueNorm, mb: Sample, carry: jax.Array | None = None):
        """Policy, value and entropy loss on a minibatch ``[M, N, ...]``, or on whole
        rollouts ``[T, M, N, ...]`` replayed from their starting actor state ``carry [M, N, H]``."""
        algo = self.algo
        policy = self.policy
        adv, target = mb.advantage, mb.target
        if mb.first is None:
            log_prob, entropy = policy.evaluate_actions(
                params["actor"], mb.obs, mb.mask, mb.action, mb.entities
            )
        else:
            if mb.carry is not None:  # one step from the stored state
                out, log_std, _ = policy.step(params["actor"], mb.obs, mb.carry, mb.first, mb.entities)
            else:
                out, log_std = policy.sequence_params(params["actor"], mb.obs, carry, mb.first, mb.entities)
            log_prob, entropy = policy.log_prob_entropy(out, log_std, mb.mask, action=mb.action)
        reduce = functools.partial(reduce_agents, how=algo.agent_loss)  # [..., N] -> []
        value_scale = 0.5 if algo.value_loss == "half_squared" else 1.0
        entropy = reduce(entropy)
        critic_in = policy.critic_input(mb.obs) if mb.critic_in is None else mb.critic_in
        value = policy.values(params, critic_in, mb.entities)
        old_value = mb.value
        if algo.normalize_values:
            target, old_value = norm.normalize(target), norm.normalize(old_value)
        if self.ppo:
            if algo.normalize_advantages:
                adv = (adv - adv.mean()) / (adv.std() + 1e-8)
            ratio = jnp.exp(log_prob - mb.log_prob)
            clipped = jnp.clip(ratio, 1.0 - algo.clip_eps, 1.0 + algo.clip_eps)
            policy_loss = -reduce(jnp.minimum(ratio * adv, clipped * adv))
            value_clipped = old_value + jnp.clip(value - old_value, -algo.clip_eps, algo.clip_eps)
            value_loss = value_scale * reduce(
                jnp.maximum(self.value_error(value - target), self.value_error(value_clipped - target))
            )
            approx_kl = ((ratio - 1.0) - (log_prob - mb.log_prob)).mean()
        else:
            policy_loss = -reduce(log_prob * jax.lax.stop_gradient(adv))
            value_loss = value_scale * reduce(self.value_error(value - target))
            approx_kl = jnp.zeros(())
        total = policy_loss + algo.vf_coef * value_loss - algo.ent_coef * entropy
        return total, {
            "policy_loss": policy_loss,
            "value_loss": value_loss,
            "entropy": entropy,
            "approx_kl": approx_kl,
        }

    def update(self, runner: ActorCriticState) -> tuple[ActorCriticState, dict[str, jax.Array]]:
        """One rollout and its gradient steps.

        Data-parallel (``data_axis`` set, inside ``shard_map``): each shard steps
        its own ``num_envs / data_shards`` environments and shuffles its own
        samples into minibatches; gradients, value statistics and metrics are
        averaged across shards, so parameters stay identical on every shard.
        """
        algo = self.algo
        key, rollout_key, epoch_key = jax.random.split(runner.key, 3)
        start_carry = self._carry(runner)  # [E, N, H]: where a recurrent actor's replay starts
        runner, batch = self.rollout(runner, self._local(rollout_key))
        adv, target = self.advantages(runner, batch)
        norm = (
            runner.value_norm.update(target, self.data_axis) if algo.normalize_values else runner.value_norm
        )
        epochs, minibatches = algo.epochs, algo.minibatches
        recurrent = self.config.sequence_minibatches  # minibatches of whole rollouts
        stored = self.policy.recurrent and not recurrent  # minibatches of steps with their stored state
        samples = Sample(
            batch.obs,
            batch.critic_in if self.centralised else None,
            batch.mask,
            batch.action,
            batch.log_prob,
            batch.value,
            adv,
            target,
            batch.first if self.policy.recurrent else None,
            batch.carry if stored else None,
            batch.entities,
        )
        if recurrent:
            # Minibatches of whole rollouts: shuffle environments, keep time order, [E, T, ...].
            units = jax.tree_util.tree_map(lambda x: jnp.swapaxes(x, 0, 1), samples)
            num_units = start_carry.shape[0]
        else:
            # Minibatches of single steps: [E * T, ...].
            # Explicit sizes, not -1: an entity view without features has zero-size leaves ([T, E, M, 0]).
            units = jax.tree_util.tree_map(
                lambda x: x.reshape(x.shape[0] * x.shape[1], *x.shape[2:]), samples
            )
            num_units = algo.num_envs * algo.num_steps // self.data_shards

        def epoch(carry, _):
            params, opt_state, key = carry
            key, perm_key = jax.random.split(key)
            order = random_permutation(perm_key, num_units)

            def split(x):
                return x[order].reshape(minibatches, num_units // minibatches, *x.shape[1:])

            shuffled = jax.tree_util.tree_map(split, units)
            carries = split(start_carry) if recurrent else jnp.zeros((minibatches, 0))  # unused
            if recurrent:  # back to time-major [T, M, ...] inside each minibatch
                shuffled = jax.tree_util.tree_map(lambda x: jnp.swapaxes(x, 1, 2), shuffled)

            def minibatch(carry, inputs):
                params, opt_state = carry
                mb, mb_carry = inputs
                grads, info = self._mean(jax.grad(self.loss, has_aux=True)(params, norm, mb, mb_carry))
                updates, opt_state = self.tx.update(grads, opt_state, params)
                info["grad_norm"] = optax.tree.norm(grads)
                return (optax.apply_updates(params, updates), opt_state), info

            (params, opt_state), info = jax.lax.scan(minibatch, (params, opt_state), (shuffled, carries))
            return (params, opt_state, key), info

        (params, opt_state, _), info = jax.lax.scan(
            epoch, (runner.params, runner.opt_state, self._local(epoch_key)), None, length=epochs
        )
        ended = batch.episode_end.astype(jnp.float32)
        episodes, return_sum = ended.sum(), (batch.episode_return * ended).sum()
        if self.data_axis is not None:
            episodes, return_sum = jax.lax.psum((episodes, return_sum), self.data_axis)
        metrics = {k: v.mean() for k, v in info.items()}
        metrics["episode_return"] = jnp.where(episodes > 0, return_sum / jnp.maximum(episodes, 1.0), jnp.nan)
        metrics["episodes"] = episodes
        metrics["reward"] = self._mean(batch.reward.sum(-1).mean())
        runner = runner.replace(
            params=params, opt_state=opt_state, value_norm=norm, key=key, update=runner.update + 1
        )
        metrics["env_steps"] = runner.update * algo.num_envs * algo.num_steps
        return runner, metrics


def build(
    config: Any, env: MultiAgentEnv, placement: Placement | None = None, learner: type = ActorCritic
) -> ActorCritic:
    """The learner for ``config`` on world ``env`` (see :mod:`marlax.algos.base`); ``learner``: the
    :class:`ActorCritic` class (a subclass changes parts of the loss, as MAT's does).

    ``placement.data_axis``/``data_shards``: train one seed data-parallel over that
    ``shard_map`` axis, each shard with ``num_envs / data_shards`` environments;
    ``placement.seed_axis``: the ``vmap`` axis the seeds are mapped over, which
    :class:`~marlax.envs.wrappers.VecEnv` agrees over on whether to reset.
    """
    placement = placement or Placement()
    algo = config.algo
    policy, _ = from_config(config, env)  # the policy marlax.policy.load rebuilds from the run
    total = config.num_updates * algo.epochs * algo.minibatches
    lr = optax.linear_schedule(algo.lr, 0.0, total) if algo.anneal_lr else algo.lr
    # The optimiser works on one flat vector of all parameters: a handful of fused ops per step
    # instead of several per parameter array (measured: Adam's share of a gradient step fell).
    tx = optax.flatten(
        optax.chain(optax.clip_by_global_norm(algo.max_grad_norm), optax.adam(lr, eps=algo.adam_eps))
    )
    vec = VecEnv(
        EpisodeStats(env),
        algo.num_envs // placement.data_shards,
        sync_axis=placement.seed_axis,
        final_entities=policy.needs_entities,
    )
    return learner(
        config, env, policy, vec, tx, config.chunk_updates, placement.data_axis, placement.data_shards
    )


LEARNERS.register("ppo", PPOConfig, build, "PPO: clipped surrogate, GAE (IPPO, MAPPO)")
LEARNERS.register("a2c", A2CConfig, build, "A2C: n-step returns, one gradient step per batch (IA2C, MAA2C)")
