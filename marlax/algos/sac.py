"""Soft actor-critic for teams: continuous (tanh-squashed Gaussian) and discrete actions.

Registered as ``algo.name = "sac"`` (:class:`SACConfig`). Every agent has its own soft Q-functions
(twin critics, each with a Polyak-averaged target) and actor, with the parameter sets of the
sharing scheme (``sharing.scheme``: independent, shared, by type, ...). ``algo.critic``:

* ``independent``: ``Q_i(o_i, a_i)`` on the agent's observation (ISAC; with ``sharing.scheme=full``
  one shared SAC policy, the paper's "single policy");
* ``centralised``: ``Q_i(s, id_i, a_i)`` on the global state and a one-hot agent id (MASAC).
  The critic sees the team's state but only the agent's own action (the analogue of MAPPO's
  ``V(s, id_i)``); critics over the joint action (MADDPG's) are not implemented.

Continuous actions (Haarnoja et al. 2018; 2019), per agent ``i`` with ``u ~ N(mu(o), sigma)``,
``a = tanh(u)`` (scaled to the world's box ``[low, high]`` only when it acts)::

    log pi(a|o) = log N(u; mu, sigma) - sum_j log(1 - tanh(u_j)^2)
    y           = r_i + gamma (1 - d) (min_k Qtarg_k(o', a') - alpha_i log pi(a'|o')),  a' ~ pi(.|o')
    L_Q         = sum_k mean (Q_k(o, a) - y)^2 / 2
    L_pi        = mean (alpha_i log pi(a~|o) - min_k Q_k(o, a~)),  a~ reparameterised
    L_alpha     = -mean log alpha_i (log pi(a~|o) + H_target),   H_target = -dim(A)

Discrete actions (Christodoulou 2019): the critic outputs ``Q(o, .) [A]`` and expectations over
the masked categorical replace the samples: ``V(o') = sum_a pi(a|o') (min_k Qtarg_k(o', a) -
alpha log pi(a|o'))``, ``L_pi = mean sum_a pi(a|o) (alpha log pi(a|o) - min_k Q_k(o, a))``, and the
target entropy is ``algo.target_entropy_scale * log(number of available actions)``.

The temperature is learned (``algo.autotune``, one ``log alpha`` per parameter set) or fixed at
``algo.alpha``. The actor's log-std is the network's state-independent parameter
(:class:`~marlax.networks.mlp.Actor`), clipped to ``[-5, 2]``; Haarnoja et al. use a
state-dependent one: a departure, which keeps the actor the same module PPO trains and exports.
The critics are the registered network kind's own modules: its critic on ``[input, action]``
(continuous), or its actor head on the critic input with ``A`` outputs (discrete).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Literal

import distrax
import jax
import jax.numpy as jnp
import optax
from flax import struct

from marlax.algos.base import Placement
from marlax.algos.replay import (
    NextActionMask,
    OffPolicyConfig,
    OffPolicyLearner,
    check_network,
    collect,
    example_transition,
    make_buffer,
    polyak,
)
from marlax.envs.core import Box, MultiAgentEnv
from marlax.envs.wrappers import EpisodeStats, VecEnv
from marlax.fields import check, doc
from marlax.networks.base import NetworkInputs
from marlax.networks.policy import Policy, PolicyOutput, from_config, masked_logits
from marlax.registry import LEARNERS, NETWORKS

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


@dataclasses.dataclass(frozen=True)
class SACConfig(OffPolicyConfig):
    """Soft actor-critic: twin soft Q critics with Polyak targets, entropy temperature."""

    name: str = doc("sac", "learner (see `marlax train --help` for every learner's section)")
    critic: Literal["independent", "centralised"] = doc(
        "independent", "Q input: each agent's observation (ISAC) or the global state and agent id (MASAC)"
    )
    actor_lr: float = doc(3e-4, "actor Adam learning rate")
    critic_lr: float = doc(3e-4, "critic Adam learning rate")
    alpha_lr: float = doc(3e-4, "temperature Adam learning rate")
    tau: float = doc(0.005, "Polyak rate of the target critics per gradient step")
    alpha: float = doc(0.2, "entropy temperature: the fixed value, or the initial one with autotune")
    autotune: bool = doc(True, "learn the temperature toward the target entropy")
    target_entropy_scale: float = doc(
        0.89, "discrete actions: target entropy as a fraction of log(available actions)"
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        for field in ("actor_lr", "critic_lr", "alpha_lr", "alpha"):
            check(getattr(self, field) > 0, f"algo.{field} must be > 0, got {getattr(self, field)}")
        check(0.0 < self.tau <= 1.0, f"algo.tau must be in (0, 1], got {self.tau}")
        check(
            0.0 <= self.target_entropy_scale <= 1.0,
            f"algo.target_entropy_scale must be in [0, 1], got {self.target_entropy_scale}",
        )

    def adapt_policy(self, policy: Policy, env: MultiAgentEnv, config: Any) -> SoftPolicy:
        """The tanh-Gaussian (or categorical) actor with twin soft Q critics."""
        return SoftPolicy.build(policy, env, config.network)


class SoftPolicy(Policy):
    """A :class:`~marlax.networks.policy.Policy` whose continuous actions are ``tanh``-squashed
    Gaussians scaled to the world's box, and whose ``params["critic"]`` are twin Q-functions
    ``[2, K, ...]``; ``apply``'s value is ``min_k Q_k`` at the most likely action (continuous)
    or its expectation under the policy (discrete)."""

    def __init__(self, base: Policy, q_network: Any, low: float, high: float):
        super().__init__(base.network, base.assignment, base.action_dim, base.continuous, base.centralised)
        self.q_network = q_network
        self.low, self.high = low, high

    @classmethod
    def build(cls, base: Policy, env: MultiAgentEnv, network: Any) -> SoftPolicy:
        spec = env.spec
        inputs = base.network.inputs
        critic_dim = inputs.critic_dim
        if base.continuous:  # Q(input, action) -> [] through the kind's critic
            q_inputs = NetworkInputs(
                env, inputs.obs_dim, spec.action_dim, critic_dim + spec.action_dim, True, base.assignment
            )
            options = network
        else:  # Q(input) -> [A] through the kind's actor head, sized like its critic
            q_inputs = NetworkInputs(env, critic_dim, spec.action_dim, critic_dim, False, base.assignment)
            hidden = getattr(network, "critic_hidden", None)
            options = network if hidden is None else dataclasses.replace(network, actor_hidden=hidden)
        q_network = NETWORKS.get(network.kind).build(options, q_inputs)
        space = spec.action_spaces[0]
        low, high = (space.low, space.high) if isinstance(space, Box) else (-1.0, 1.0)
        return cls(base, q_network, float(low), float(high))

    def init(self, key: jax.Array) -> dict[str, Any]:
        """``{"actor": [K, ...], "critic": [2, K, ...]}`` (twin Q-functions, one set after another)."""
        actor_key, critic_key = jax.random.split(key)
        part = "critic" if self.continuous else "actor"
        twins = jax.lax.map(lambda k: self.q_network.init(k)[part], jax.random.split(critic_key, 2))
        return {"actor": self.network.init(actor_key)["actor"], "critic": twins}

    def to_env(self, squashed: jax.Array) -> jax.Array:
        """Actions in ``[-1, 1]`` -> the world's box ``[low, high]``."""
        return self.low + (squashed + 1.0) * (0.5 * (self.high - self.low))

    def q_values(self, critic: Any, critic_in: jax.Array, action: jax.Array | None = None) -> jax.Array:
        """Twin Q-values ``[2, ..., N]`` of ``action [..., N, A]`` in ``[-1, 1]`` (continuous), or
        ``[2, ..., N, A]`` of every action (discrete)."""
        if self.continuous:
            x = jnp.concatenate([critic_in, action], axis=-1)
            return jax.vmap(lambda p: self.q_network.critic(p, x))(critic)
        lead = critic_in.shape[:-2]
        carry = jnp.zeros((*critic_in.shape[:-1], 0))

        def one(p):
            return self.q_network.actor(p, critic_in, carry, jnp.ones(lead, bool))[0]

        return jax.vmap(one)(critic)

    def distribution(
        self, out: jax.Array, log_std: jax.Array, mask: jax.Array | None
    ) -> distrax.Distribution:
        if not self.continuous:
            return super().distribution(out, log_std, mask)
        base = distrax.MultivariateNormalDiag(out, jnp.exp(jnp.clip(log_std, LOG_STD_MIN, LOG_STD_MAX)))
        scale = 0.5 * (self.high - self.low)
        bijector = distrax.Chain([distrax.ScalarAffine(self.low + scale, scale), distrax.Tanh()])
        return distrax.Transformed(base, distrax.Block(bijector, 1))

    def most_likely(self, out: jax.Array, mask: jax.Array | None) -> jax.Array:
        return self.to_env(jnp.tanh(out)) if self.continuous else super().most_likely(out, mask)

    def apply(
        self, params, obs, mask=None, entities=None, carry=None, state=None, first=None
    ) -> PolicyOutput:
        lead = obs.shape[:-2]
        out, log_std = self.action_params(params["actor"], obs)
        critic_in = self.critic_input(obs, state)
        if self.continuous:
            value = self.q_values(params["critic"], critic_in, jnp.tanh(out)).min(0)
        else:
            probs = jax.nn.softmax(masked_logits(out, mask))
            value = (probs * self.q_values(params["critic"], critic_in).min(0)).sum(-1)
        return PolicyOutput(self.distribution(out, log_std, mask), out, value, self.initial_carry(lead))


def squashed_sample(out: jax.Array, log_std: jax.Array, noise: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Reparameterised ``a = tanh(mu + sigma * noise)`` ``[..., A]`` and ``log pi(a)`` ``[...]`` in
    the ``[-1, 1]`` action space (distrax's numerically stable ``tanh`` log-determinant)."""
    std = jnp.exp(jnp.clip(log_std, LOG_STD_MIN, LOG_STD_MAX))
    u = out + std * noise
    log_prob = distrax.Normal(out, std).log_prob(u) - distrax.Tanh().forward_log_det_jacobian(u)
    return jnp.tanh(u), log_prob.sum(-1)


@struct.dataclass
class SACState:
    """Everything training needs; checkpointing it is resuming it.

    Attributes:
        params: ``{"actor": [K, ...], "critic": [2, K, ...]}`` (what the policy acts with).
        target: the target critics ``[2, K, ...]``.
        log_alpha: ``[K]`` log temperature per parameter set.
        opt_state: optax states of the actor, the critics and the temperature.
        buffer: the flashbax replay buffer's state (None in a checkpoint without it).
        env_state: batched world state ``[E, ...]``; obs: ``[E, N, D]``.
        key: PRNG key; update: updates done ``[]``.
    """

    params: Any
    target: Any
    log_alpha: jax.Array
    opt_state: Any
    buffer: Any
    env_state: Any
    obs: jax.Array
    key: jax.Array
    update: jax.Array


METRICS = ("critic_loss", "actor_loss", "alpha", "entropy", "q_mean")


@dataclasses.dataclass
class SAC(OffPolicyLearner):
    """Pure ``init`` and ``update_chunk`` for one seed; a :class:`~marlax.algos.base.Learner`."""

    config: Any
    env: MultiAgentEnv
    policy: SoftPolicy
    vec: VecEnv
    buffer: Any
    chunk_updates: int
    metric_names: tuple[str, ...] = (*METRICS, "episode_return", "episodes", "reward", "env_steps")
    finite_metrics: tuple[str, ...] = ("critic_loss", "actor_loss")

    @property
    def algo(self) -> SACConfig:
        return self.config.algo

    @property
    def optimisers(self) -> tuple[optax.GradientTransformation, ...]:
        algo = self.algo
        return optax.adam(algo.actor_lr), optax.adam(algo.critic_lr), optax.adam(algo.alpha_lr)

    def _act(self, actor: Any, key: jax.Array, obs: jax.Array, mask: jax.Array):
        """Sampled actions: stored ``[E, N, A]`` in ``[-1, 1]`` and the world's, or ``[E, N]`` both."""
        out, log_std = self.policy.action_params(actor, obs)
        noise = self.policy.sampling_noise(key, obs.shape[:-2])
        if self.policy.continuous:
            squashed, _ = squashed_sample(out, log_std, noise)
            return squashed, self.policy.to_env(squashed)
        action, _ = self.policy.sample_with_noise(out, log_std, mask, noise)
        return action, action

    def init(self, key: jax.Array) -> SACState:
        param_key, env_key, key = jax.random.split(key, 3)
        params = self.policy.init(param_key)
        obs, env_state = self.vec.reset(env_key)
        action = self._act(params["actor"], key, obs[:1], self.vec.action_mask(env_state)[:1])[0][0]
        central = self.policy.centralised
        buffer = self.buffer.init(example_transition(self.vec, obs, env_state, action, central))
        k = self.policy.assignment.num_sets
        log_alpha = jnp.full((k,), jnp.log(self.algo.alpha))
        actor_tx, critic_tx, alpha_tx = self.optimisers
        opt_state = (
            actor_tx.init(params["actor"]),
            critic_tx.init(params["critic"]),
            alpha_tx.init(log_alpha),
        )
        zero = jnp.zeros((), jnp.int32)
        return SACState(params, params["critic"], log_alpha, opt_state, buffer, env_state, obs, key, zero)

    def _inputs(self, obs: jax.Array, state: jax.Array | None) -> jax.Array:
        return self.policy.critic_input(obs, state)

    def _targets(self, params, target, alpha, batch, key) -> jax.Array:
        """Soft Bellman targets ``y [B, N]`` (bootstrapping unless the episode terminated)."""
        policy = self.policy
        out, log_std = policy.action_params(params["actor"], batch.next_obs)
        next_in = self._inputs(batch.next_obs, batch.next_state)
        if policy.continuous:
            noise = policy.sampling_noise(key, out.shape[:-2])
            action, log_prob = squashed_sample(out, log_std, noise)
            value = policy.q_values(target, next_in, action).min(0) - alpha * log_prob
        else:
            log_p = jax.nn.log_softmax(masked_logits(out, batch.next_mask))
            soft_q = policy.q_values(target, next_in).min(0) - alpha[..., None] * log_p
            value = jnp.sum(jnp.where(batch.next_mask, jnp.exp(log_p) * soft_q, 0.0), axis=-1)
        keep = self.algo.gamma * (1.0 - batch.terminated.astype(jnp.float32))[:, None]
        return batch.reward + keep * value

    def critic_loss(self, critic, batch, y) -> tuple[jax.Array, jax.Array]:
        q = self.policy.q_values(critic, self._inputs(batch.obs, batch.state), *self._taken(batch))
        if not self.policy.continuous:  # the taken action's value
            taken = jnp.broadcast_to(batch.action[None, ..., None].astype(jnp.int32), (*q.shape[:-1], 1))
            q = jnp.take_along_axis(q, taken, axis=-1)[..., 0]
        return 0.5 * ((q - y) ** 2).mean(axis=(1, 2)).sum(), q.mean()

    def _taken(self, batch) -> tuple[jax.Array, ...]:
        return (batch.action,) if self.policy.continuous else ()

    def actor_loss(self, actor, critic, alpha, batch, key) -> tuple[jax.Array, jax.Array]:
        """Policy loss and the entropy estimate ``[B, N]`` (``-log pi`` of a sample, or exact)."""
        policy = self.policy
        out, log_std = policy.action_params(actor, batch.obs)
        critic_in = self._inputs(batch.obs, batch.state)
        if policy.continuous:
            noise = policy.sampling_noise(key, out.shape[:-2])
            action, log_prob = squashed_sample(out, log_std, noise)
            q = policy.q_values(critic, critic_in, action).min(0)
            return (alpha * log_prob - q).mean(), -log_prob
        log_p = jax.nn.log_softmax(masked_logits(out, batch.mask))
        probs = jnp.where(batch.mask, jnp.exp(log_p), 0.0)
        q = policy.q_values(critic, critic_in).min(0)
        loss = jnp.sum(probs * (alpha[..., None] * log_p - q), axis=-1)
        return loss.mean(), -jnp.sum(jnp.where(batch.mask, probs * log_p, 0.0), axis=-1)

    def target_entropy(self, mask: jax.Array) -> jax.Array:
        """``[B, N]``: ``-dim(A)`` (continuous) or a fraction of ``log(available actions)``."""
        if self.policy.continuous:
            return jnp.full(mask.shape[:-1], -float(self.policy.action_dim))
        return self.algo.target_entropy_scale * jnp.log(mask.sum(-1).astype(jnp.float32))

    def gradient_step(self, carry, key):
        """One step of the critics, the actor, the temperature and the target critics."""
        params, target, log_alpha, opt_state, buffer = carry
        algo = self.algo
        actor_tx, critic_tx, alpha_tx = self.optimisers
        sample_key, target_key, actor_key = jax.random.split(key, 3)
        batch = self.buffer.sample(buffer, sample_key).experience  # [B, ...]
        groups = jnp.asarray(self.policy.assignment.groups)
        alpha = jnp.exp(log_alpha)[groups]  # [N]
        y = jax.lax.stop_gradient(self._targets(params, target, alpha, batch, target_key))
        (critic_loss, q_mean), grads = jax.value_and_grad(self.critic_loss, has_aux=True)(
            params["critic"], batch, y
        )
        updates, critic_opt = critic_tx.update(grads, opt_state[1], params["critic"])
        critic = optax.apply_updates(params["critic"], updates)
        (actor_loss, entropy), grads = jax.value_and_grad(self.actor_loss, has_aux=True)(
            params["actor"], critic, alpha, batch, actor_key
        )
        updates, actor_opt = actor_tx.update(grads, opt_state[0], params["actor"])
        actor = optax.apply_updates(params["actor"], updates)
        alpha_opt = opt_state[2]
        if algo.autotune:
            gap = jax.lax.stop_gradient(self.target_entropy(batch.mask) - entropy)  # [B, N]

            def alpha_loss(log_alpha):
                return -(log_alpha[groups] * gap).mean()

            updates, alpha_opt = alpha_tx.update(jax.grad(alpha_loss)(log_alpha), alpha_opt, log_alpha)
            log_alpha = optax.apply_updates(log_alpha, updates)
        target = polyak(target, critic, algo.tau)
        info = {
            "critic_loss": critic_loss,
            "actor_loss": actor_loss,
            "alpha": alpha.mean(),
            "entropy": entropy.mean(),
            "q_mean": q_mean,
        }
        params = {"actor": actor, "critic": critic}
        return (params, target, log_alpha, (actor_opt, critic_opt, alpha_opt), buffer), info

    def update(self, state: SACState) -> tuple[SACState, dict[str, jax.Array]]:
        """One collection of ``num_envs * num_steps`` steps, then ``gradient_steps`` gradient steps
        (none while the buffer holds fewer than ``learning_starts`` transitions)."""
        algo = self.algo
        key, collect_key, learn_key = jax.random.split(state.key, 3)
        act = lambda k, o, m: self._act(state.params["actor"], k, o, m)  # noqa: E731
        obs, env_state, batch, stats = collect(
            self.vec, act, state.obs, state.env_state, collect_key, algo.num_steps, self.policy.centralised
        )
        buffer = self.buffer.add(state.buffer, jax.tree_util.tree_map(lambda x: jnp.swapaxes(x, 0, 1), batch))
        carry = (state.params, state.target, state.log_alpha, state.opt_state, buffer)
        keys = jax.random.split(learn_key, algo.gradient_steps)

        def learn(carry):
            carry, info = jax.lax.scan(self.gradient_step, carry, keys)
            return carry, {k: v.mean() for k, v in info.items()}

        def wait(carry):
            return carry, {k: jnp.zeros(()) for k in METRICS}

        carry, metrics = jax.lax.cond(self.buffer.can_sample(buffer), learn, wait, carry)
        params, target, log_alpha, opt_state, buffer = carry
        update = state.update + 1
        metrics.update(stats.metrics())
        metrics["env_steps"] = update * algo.batch_steps
        new = SACState(params, target, log_alpha, opt_state, buffer, env_state, obs, key, update)
        return new, metrics


def build(config: Any, env: MultiAgentEnv, placement: Placement | None = None) -> SAC:
    """The SAC learner for ``config`` on world ``env`` (see :mod:`marlax.algos.base`)."""
    placement = placement or Placement()
    policy, _ = from_config(config, env)
    check_network(policy, "sac")
    vec = VecEnv(NextActionMask(EpisodeStats(env)), config.algo.num_envs, sync_axis=placement.seed_axis)
    return SAC(config, env, policy, vec, make_buffer(config.algo), config.chunk_updates)


LEARNERS.register(
    "sac", SACConfig, build, "soft actor-critic, continuous or discrete (ISAC, shared SAC, MASAC)"
)
