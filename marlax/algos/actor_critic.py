"""On-policy actor-critic learners: PPO and A2C, with independent or centralised critics.

One implementation serves four algorithms, chosen by two flags of
:class:`~marlax.experiment.config.AlgoConfig`:

* ``name="ppo"``: clipped surrogate objective, GAE(lambda), ``update_epochs``
  passes over ``num_minibatches`` minibatches, clipped value loss (as in the
  PPO and MAPPO papers and JaxMARL's IPPO).
* ``name="a2c"``: the A2C of the SePS paper: n-step returns (``num_steps`` = n,
  i.e. GAE with lambda = 1 over the rollout), one gradient step per batch,
  entropy regularisation, Adam. ``clip_eps``, ``gae_lambda``,
  ``update_epochs``, ``num_minibatches`` and ``normalize_advantages`` are
  ignored.
* ``critic="independent"``: each agent's critic sees its own observation
  (IPPO / IA2C); ``critic="centralised"``: it sees the global state and a
  one-hot agent id (MAPPO / MAA2C).

Both bootstrap on truncation (from ``V(final observation)``) and not on
termination. The whole training state is one :class:`RunnerState`; ``init``
and ``update_chunk`` are pure and can be ``jit``-ed and ``vmap``-ped over seeds.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import optax
from flax import struct
from jax.flatten_util import ravel_pytree

from marlax.envs.core import Box, MultiAgentEnv
from marlax.envs.wrappers import AgentId, EpisodeStats, VecEnv
from marlax.networks.policy import Policy, PolicyConfig
from marlax.sharing.assignment import Assignment, resolve


def random_permutation(key: jax.Array, n: int) -> jax.Array:
    """A random permutation of ``0..n-1`` ``[n]`` int32 from one sort of 32-bit words.

    Each word holds random bits above the index (``ceil(log2 n)`` low bits), so
    sorting the words shuffles the indices. XLA:CPU sorts one unsigned integer
    operand several times faster than the key-value sort of ``argsort`` (2048
    elements: 0.10 ms against 0.85 ms); indices whose random bits tie keep their
    order, which for ``n = 2048`` (21 random bits) concerns one pair per shuffle
    on average.
    """
    index_bits = max(1, (n - 1).bit_length())
    if index_bits > 24:
        raise ValueError(f"random_permutation: n = {n} needs more than 24 index bits")
    low = jnp.uint32((1 << index_bits) - 1)
    words = (jax.random.bits(key, (n,), jnp.uint32) & ~low) | jnp.arange(n, dtype=jnp.uint32)
    return (jnp.sort(words) & low).astype(jnp.int32)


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
class RunnerState:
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


@struct.dataclass
class Sample:
    """What the loss needs of each step: ``[M, N, ...]`` in a minibatch of steps, or
    ``[T, M, N, ...]`` in a minibatch of whole rollouts (recurrent actor).

    ``critic_in`` is None for an independent critic, which reads ``obs``;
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


def build_env(env: MultiAgentEnv, assignment: Assignment) -> MultiAgentEnv:
    """The training view of ``env``: agent ids if the scheme asks for them, episode statistics."""
    if assignment.agent_id:
        env = AgentId(env)
    return EpisodeStats(env)


def critic_input(obs: jax.Array, global_state: jax.Array, centralised: bool) -> jax.Array:
    """``[..., N, C]``: the observation, or the global state ``[..., S]`` with a one-hot id."""
    if not centralised:
        return obs
    n = obs.shape[-2]
    state = jnp.broadcast_to(global_state[..., None, :], (*obs.shape[:-1], global_state.shape[-1]))
    ids = jnp.broadcast_to(jnp.eye(n, dtype=obs.dtype), (*obs.shape[:-1], n))
    return jnp.concatenate([state, ids], axis=-1)


@dataclasses.dataclass
class Trainer:
    """Pure ``init`` and ``update_chunk`` for one seed (vmap over seeds outside)."""

    config: Any
    env: MultiAgentEnv
    policy: Policy
    vec: VecEnv
    tx: optax.GradientTransformation
    chunk_updates: int
    data_axis: str | None = None
    data_shards: int = 1
    # Jitted functions built on this trainer (evaluation, say), so repeated calls reuse them.
    compiled_cache: dict = dataclasses.field(default_factory=dict, repr=False, compare=False)

    @property
    def centralised(self) -> bool:
        return self.config.algo.critic == "centralised"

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

    def init(self, key: jax.Array) -> RunnerState:
        """Fresh parameters, optimiser and environments for one seed (this shard's environments)."""
        param_key, env_key, key = jax.random.split(key, 3)
        params = self.policy.init(param_key)
        obs, env_state = self.vec.reset(self._local(env_key))
        num_envs = obs.shape[0]
        return RunnerState(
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
        self, runner: RunnerState, active: jax.Array | None = None
    ) -> tuple[RunnerState, dict[str, jax.Array]]:
        """``chunk_updates`` updates in one ``lax.scan``; metrics are ``[U]`` per name.

        ``active`` (``[]`` int32, the same for every seed): only the first
        ``active`` updates run, the rest leave the state as it is and report
        zero metrics. The last, shorter chunk of a run thus reuses the compiled
        program instead of compiling another; the predicate is not batched over
        seeds, so the skipped updates cost nothing even under ``vmap``.
        """
        if active is None:
            return jax.lax.scan(lambda r, _: self.update(r), runner, None, length=self.chunk_updates)
        # Wrapped in jit so that the branch below reuses the trace that finding the output shapes made
        # (tracing the update is a sizeable part of compiling the chunk).
        update = jax.jit(self.update)
        shapes = jax.eval_shape(update, runner)[1]

        def skip(r: RunnerState) -> tuple[RunnerState, dict[str, jax.Array]]:
            return r, jax.tree_util.tree_map(lambda x: jnp.zeros(x.shape, x.dtype), shapes)

        def body(r: RunnerState, i: jax.Array) -> tuple[RunnerState, dict[str, jax.Array]]:
            return jax.lax.cond(i < active, update, skip, r)

        return jax.lax.scan(body, runner, jnp.arange(self.chunk_updates))

    def _values(self, critic_params: Any, critic_in: jax.Array, norm: ValueNorm) -> jax.Array:
        raw = self.policy.value(critic_params, critic_in)
        return norm.denormalize(raw) if self.config.algo.normalize_values else raw

    def _carry(self, runner: RunnerState) -> jax.Array:
        """The actor state ``[E, N, H]`` (an empty ``H = 0`` one for a feed-forward actor)."""
        if runner.carry is not None:
            return runner.carry
        return self.policy.initial_carry((runner.obs.shape[0],))

    def rollout(self, runner: RunnerState, key: jax.Array) -> tuple[RunnerState, Batch]:
        """Collect ``num_steps`` steps from the environments, sampling with ``key``."""
        params = runner.params
        space = self.env.spec.action_spaces[0]

        def step(carry, inputs):
            obs, env_state, actor_carry, first = carry
            noise, step_key = inputs
            mask = self.vec.action_mask(env_state)
            cin = critic_input(obs, self.vec.global_state(env_state), self.centralised)
            start_carry = actor_carry
            out, log_std, actor_carry = self.policy.step(params["actor"], obs, actor_carry, first)
            action, log_prob = self.policy.sample_with_noise(out, log_std, mask, noise)
            env_action = jnp.clip(action, space.low, space.high) if isinstance(space, Box) else action
            next_obs, env_state, reward, terminated, truncated, info = self.vec.step(
                step_key, env_state, env_action
            )
            final_cin = critic_input(info["final_obs"], info["final_global_state"], self.centralised)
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
            )
            next_first = jnp.logical_or(terminated, truncated)  # auto-reset: next_obs opens an episode
            return (next_obs, env_state, actor_carry, next_first), transition

        # Every step's random numbers, drawn before the loop (see Policy.sampling_noise).
        steps = self.config.algo.num_steps
        noise_key, env_key = jax.random.split(key)
        noise = self.policy.sampling_noise(noise_key, (steps, runner.obs.shape[0]))  # [T, E, N, A]
        start = (runner.obs, runner.env_state, self._carry(runner), runner.first)
        (obs, env_state, actor_carry, first), batch = jax.lax.scan(
            step, start, (noise, jax.random.split(env_key, steps))
        )
        actor_carry = actor_carry if self.policy.recurrent else None
        # The critic does not act, so its values of the whole rollout come from one batched call
        # (one large matmul per layer) instead of T small ones inside the loop.
        batch = batch.replace(value=self._values(params["critic"], batch.critic_in, runner.value_norm))
        return runner.replace(obs=obs, env_state=env_state, carry=actor_carry, first=first), batch

    def advantages(self, runner: RunnerState, batch: Batch) -> tuple[jax.Array, jax.Array]:
        """GAE advantages and value targets ``[T, E, N]``, bootstrapping on truncation only."""
        algo = self.config.algo
        lam = 1.0 if algo.name == "a2c" else algo.gae_lambda
        last_cin = critic_input(runner.obs, self.vec.global_state(runner.env_state), self.centralised)
        last_value = self._values(runner.params["critic"], last_cin, runner.value_norm)
        final_value = self._values(runner.params["critic"], batch.final_critic_in, runner.value_norm)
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

    def loss(self, params, norm: ValueNorm, mb: Sample, carry: jax.Array | None = None):
        """Policy, value and entropy loss on a minibatch ``[M, N, ...]``, or on whole
        rollouts ``[T, M, N, ...]`` replayed from their starting actor state ``carry [M, N, H]``."""
        algo = self.config.algo
        adv, target = mb.advantage, mb.target
        if mb.first is None:
            out, log_std = self.policy.action_params(params["actor"], mb.obs)
        elif mb.carry is not None:  # one step from the stored state
            out, log_std, _ = self.policy.step(params["actor"], mb.obs, mb.carry, mb.first)
        else:
            out, log_std = self.policy.sequence_params(params["actor"], mb.obs, carry, mb.first)
        log_prob, entropy = self.policy.log_prob_entropy(out, log_std, mb.mask, mb.action)
        entropy = entropy.mean()
        value = self.policy.value(params["critic"], mb.obs if mb.critic_in is None else mb.critic_in)
        old_value = mb.value
        if algo.normalize_values:
            target, old_value = norm.normalize(target), norm.normalize(old_value)
        if algo.name == "ppo":
            if algo.normalize_advantages:
                adv = (adv - adv.mean()) / (adv.std() + 1e-8)
            ratio = jnp.exp(log_prob - mb.log_prob)
            clipped = jnp.clip(ratio, 1.0 - algo.clip_eps, 1.0 + algo.clip_eps)
            policy_loss = -jnp.minimum(ratio * adv, clipped * adv).mean()
            value_clipped = old_value + jnp.clip(value - old_value, -algo.clip_eps, algo.clip_eps)
            value_loss = 0.5 * jnp.maximum((value - target) ** 2, (value_clipped - target) ** 2).mean()
            approx_kl = ((ratio - 1.0) - (log_prob - mb.log_prob)).mean()
        else:
            policy_loss = -(log_prob * jax.lax.stop_gradient(adv)).mean()
            value_loss = 0.5 * ((value - target) ** 2).mean()
            approx_kl = jnp.zeros(())
        total = policy_loss + algo.vf_coef * value_loss - algo.ent_coef * entropy
        return total, {
            "policy_loss": policy_loss,
            "value_loss": value_loss,
            "entropy": entropy,
            "approx_kl": approx_kl,
        }

    def update(self, runner: RunnerState) -> tuple[RunnerState, dict[str, jax.Array]]:
        """One rollout and its gradient steps.

        Data-parallel (``data_axis`` set, inside ``shard_map``): each shard steps
        its own ``num_envs / data_shards`` environments and shuffles its own
        samples into minibatches; gradients, value statistics and metrics are
        averaged across shards, so parameters stay identical on every shard.
        """
        algo = self.config.algo
        key, rollout_key, epoch_key = jax.random.split(runner.key, 3)
        start_carry = self._carry(runner)  # [E, N, H]: where a recurrent actor's replay starts
        runner, batch = self.rollout(runner, self._local(rollout_key))
        adv, target = self.advantages(runner, batch)
        norm = (
            runner.value_norm.update(target, self.data_axis) if algo.normalize_values else runner.value_norm
        )
        epochs, minibatches = (1, 1) if algo.name == "a2c" else (algo.update_epochs, algo.num_minibatches)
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
        )
        if recurrent:
            # Minibatches of whole rollouts: shuffle environments, keep time order, [E, T, ...].
            units = jax.tree_util.tree_map(lambda x: jnp.swapaxes(x, 0, 1), samples)
            num_units = start_carry.shape[0]
        else:
            # Minibatches of single steps: [E * T, ...].
            units = jax.tree_util.tree_map(lambda x: x.reshape(-1, *x.shape[2:]), samples)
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


def make(
    config: Any,
    env: MultiAgentEnv,
    assignment: Assignment | None = None,
    data_axis: str | None = None,
    data_shards: int = 1,
    reset_slots: int | None = None,
    seed_axis: str | None = None,
) -> Trainer:
    """Build the trainer for ``config`` on ``env`` (unwrapped world).

    ``data_axis``/``data_shards``: train one seed data-parallel over that
    ``shard_map`` axis, each shard with ``num_envs / data_shards`` environments.
    ``reset_slots``, ``seed_axis``: :class:`~marlax.envs.wrappers.VecEnv`'s ``reset_slots`` (None:
    its default for the world) and ``sync_axis`` (the ``vmap`` axis the seeds are mapped over).
    """
    assignment = assignment or resolve(config.sharing.scheme, env.spec)
    train_env = build_env(env, assignment)
    spec = train_env.spec
    centralised = config.algo.critic == "centralised"
    critic_dim = spec.state_dim + spec.num_agents if centralised else spec.obs_dim
    policy = Policy(
        PolicyConfig(
            spec.obs_dim,
            spec.action_dim,
            critic_dim,
            not spec.discrete,
            tuple(config.network.actor_hidden),
            tuple(config.network.critic_hidden),
            config.network.activation,
            config.network.actor_gru,
        ),
        assignment,
    )
    algo = config.algo
    steps_per_update = 1 if algo.name == "a2c" else algo.update_epochs * algo.num_minibatches
    total = config.num_updates * steps_per_update
    lr = optax.linear_schedule(algo.lr, 0.0, total) if algo.anneal_lr else algo.lr
    # The optimiser works on one flat vector of all parameters: a handful of fused ops per step
    # instead of several per parameter array (measured: Adam's share of a gradient step fell).
    tx = optax.flatten(
        optax.chain(optax.clip_by_global_norm(algo.max_grad_norm), optax.adam(lr, eps=algo.adam_eps))
    )
    vec = VecEnv(train_env, algo.num_envs // data_shards, reset_slots, seed_axis)
    return Trainer(config, train_env, policy, vec, tx, config.chunk_updates, data_axis, data_shards)
