"""Independent deep Q-learning: double DQN per agent, the value-based baseline.

Registered as ``algo.name = "iql"`` (:class:`IQLConfig`). Each agent learns ``Q_i(o_i, .) [A]``
from its own reward with the parameter sets of the sharing scheme; the Q-network is the policy's
actor (its logits are the Q-values), so the standalone policy (:func:`marlax.policy.load`) acts
greedily with it. Per transition, with the online parameters ``theta`` and the target's
``theta^-`` (double DQN, van Hasselt et al. 2016)::

    a*  = argmax_{a available in o'} Q(o', a; theta)
    y   = r_i + gamma (1 - d) Q(o', a*; theta^-)
    L   = mean huber(Q(o, a; theta) - y)          (Huber with delta 1, as Mnih et al. 2015 clip)

Actions are epsilon-greedy over the available actions (masked argmax; the random action is
uniform over the mask), epsilon decaying linearly from ``epsilon_start`` to ``epsilon_end`` over
the first ``epsilon_fraction`` of training, per agent. The target copies the online parameters
every ``target_update_interval`` gradient steps (``tau = 1``) or moves toward them by ``tau``.
Evaluation in ``sample`` mode acts epsilon-greedily at ``epsilon_end``; ``greedy`` mode takes the
argmax. The policy's value head is not trained by this learner; ``apply``'s value is the greedy
action's Q-value.
"""

from __future__ import annotations

import dataclasses
from typing import Any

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
from marlax.envs.core import MultiAgentEnv
from marlax.envs.wrappers import EpisodeStats, VecEnv
from marlax.errors import MarlaxError
from marlax.fields import check, doc
from marlax.networks.policy import Policy, PolicyOutput, from_config, masked_logits
from marlax.registry import LEARNERS


@dataclasses.dataclass(frozen=True)
class IQLConfig(OffPolicyConfig):
    """Independent double DQN with a target network and a linear epsilon schedule."""

    name: str = doc("iql", "learner (see `marlax train --help` for every learner's section)")
    lr: float = doc(5e-4, "Adam learning rate")
    max_grad_norm: float = doc(10.0, "global gradient-norm clip")
    epsilon_start: float = doc(1.0, "exploration rate at the start")
    epsilon_end: float = doc(0.05, "exploration rate after the decay (and in sampled evaluation)")
    epsilon_fraction: float = doc(0.5, "fraction of training over which epsilon decays linearly")
    target_update_interval: int = doc(200, "gradient steps between target updates")
    tau: float = doc(1.0, "target update rate (1: copy the online parameters)")

    def __post_init__(self) -> None:
        super().__post_init__()
        check(self.lr > 0, f"algo.lr must be > 0, got {self.lr}")
        check(self.max_grad_norm > 0, f"algo.max_grad_norm must be > 0, got {self.max_grad_norm}")
        for field in ("epsilon_start", "epsilon_end"):
            value = getattr(self, field)
            check(0.0 <= value <= 1.0, f"algo.{field} must be in [0, 1], got {value}")
        check(
            0.0 < self.epsilon_fraction <= 1.0,
            f"algo.epsilon_fraction must be in (0, 1], got {self.epsilon_fraction}",
        )
        check(
            self.target_update_interval >= 1,
            f"algo.target_update_interval must be >= 1, got {self.target_update_interval}",
        )
        check(0.0 < self.tau <= 1.0, f"algo.tau must be in (0, 1], got {self.tau}")

    def adapt_policy(self, policy: Policy, env: MultiAgentEnv, config: Any) -> QPolicy:
        """The Q-network acting epsilon-greedily (sampled) or greedily."""
        if not env.spec.discrete:
            raise MarlaxError(f"algo.name=iql needs discrete actions; {env.spec.name} has continuous ones")
        return QPolicy(policy, self.epsilon_end)


class QPolicy(Policy):
    """A policy whose actor's outputs ``[..., N, A]`` are Q-values: sampled actions are
    epsilon-greedy over the available ones, the most likely is the masked argmax."""

    def __init__(self, base: Policy, epsilon: float):
        super().__init__(base.network, base.assignment, base.action_dim, base.continuous, base.centralised)
        self.epsilon = epsilon

    def epsilon_greedy(self, key: jax.Array, q: jax.Array, mask: jax.Array | None, epsilon) -> jax.Array:
        """``[..., N]`` int32: a uniform available action with probability ``epsilon``, else the argmax."""
        explore_key, random_key = jax.random.split(key)
        mask = jnp.ones(q.shape, bool) if mask is None else mask
        uniform = jax.random.categorical(random_key, jnp.where(mask, 0.0, -jnp.inf)).astype(jnp.int32)
        explore = jax.random.uniform(explore_key, q.shape[:-1]) < epsilon
        return jnp.where(explore, uniform, self.most_likely(q, mask))

    def act(self, actor_params, key, obs, mask, carry, first, greedy=False, entities=None):
        q, _, carry = self.step(actor_params, obs, carry, first, entities)
        if greedy:
            return self.most_likely(q, mask), carry
        return self.epsilon_greedy(key, q, mask, self.epsilon), carry

    def apply(
        self, params, obs, mask=None, entities=None, carry=None, state=None, first=None
    ) -> PolicyOutput:
        out = super().apply(params, obs, mask, entities, carry, state, first)
        value = jnp.max(masked_logits(out.logits, mask), axis=-1)
        return out.replace(value=value)


@struct.dataclass
class IQLState:
    """Everything training needs; checkpointing it is resuming it.

    Attributes:
        params: the policy's ``{"actor": [K, ...] (the Q-network), "critic": ...}`` (untrained).
        target: the target Q-network ``[K, ...]``.
        opt_state: optax state of the Q-network.
        buffer: the flashbax replay buffer's state (None in a checkpoint without it).
        env_state: batched world state ``[E, ...]``; obs: ``[E, N, D]``.
        key: PRNG key; update: updates done ``[]``; steps: gradient steps done ``[]``.
    """

    params: Any
    target: Any
    opt_state: Any
    buffer: Any
    env_state: Any
    obs: jax.Array
    key: jax.Array
    update: jax.Array
    steps: jax.Array


METRICS = ("q_loss", "q_mean", "epsilon", "grad_norm")


@dataclasses.dataclass
class IQL(OffPolicyLearner):
    """Pure ``init`` and ``update_chunk`` for one seed; a :class:`~marlax.algos.base.Learner`."""

    config: Any
    env: MultiAgentEnv
    policy: QPolicy
    vec: VecEnv
    buffer: Any
    tx: optax.GradientTransformation
    chunk_updates: int
    metric_names: tuple[str, ...] = (*METRICS, "episode_return", "episodes", "reward", "env_steps")
    finite_metrics: tuple[str, ...] = ("q_loss",)

    @property
    def algo(self) -> IQLConfig:
        return self.config.algo

    def epsilon(self, env_steps: jax.Array) -> jax.Array:
        """The exploration rate ``[]`` after ``env_steps`` steps per seed (linear decay)."""
        algo = self.algo
        horizon = algo.epsilon_fraction * self.config.num_updates * algo.batch_steps
        progress = jnp.minimum(env_steps / horizon, 1.0)
        return algo.epsilon_start + progress * (algo.epsilon_end - algo.epsilon_start)

    def q(self, actor: Any, obs: jax.Array) -> jax.Array:
        """Q-values ``[..., N, A]``."""
        return self.policy.action_params(actor, obs)[0]

    def init(self, key: jax.Array) -> IQLState:
        param_key, env_key, key = jax.random.split(key, 3)
        params = self.policy.init(param_key)
        obs, env_state = self.vec.reset(env_key)
        action = jnp.zeros((obs.shape[1],), jnp.int32)
        buffer = self.buffer.init(example_transition(self.vec, obs, env_state, action, False))
        zero = jnp.zeros((), jnp.int32)
        actor = params["actor"]
        return IQLState(params, actor, self.tx.init(actor), buffer, env_state, obs, key, zero, zero)

    def loss(self, actor: Any, target: Any, batch) -> tuple[jax.Array, jax.Array]:
        """Double-DQN Huber loss over ``[B, N]`` and the mean Q-value of the taken actions."""
        next_online = masked_logits(self.q(actor, batch.next_obs), batch.next_mask)
        best = jnp.argmax(next_online, axis=-1)[..., None]  # [B, N, 1]
        next_q = jnp.take_along_axis(self.q(target, batch.next_obs), best, axis=-1)[..., 0]
        keep = self.algo.gamma * (1.0 - batch.terminated.astype(jnp.float32))[:, None]
        y = jax.lax.stop_gradient(batch.reward + keep * next_q)
        q = jnp.take_along_axis(self.q(actor, batch.obs), batch.action[..., None], axis=-1)[..., 0]
        return optax.huber_loss(q, y, delta=1.0).mean(), q.mean()

    def gradient_step(self, carry, key):
        actor, target, opt_state, steps, buffer = carry
        algo = self.algo
        batch = self.buffer.sample(buffer, key).experience  # [B, ...]
        (loss, q_mean), grads = jax.value_and_grad(self.loss, has_aux=True)(actor, target, batch)
        updates, opt_state = self.tx.update(grads, opt_state, actor)
        actor = optax.apply_updates(actor, updates)
        steps = steps + 1
        rate = jnp.where(steps % algo.target_update_interval == 0, algo.tau, 0.0)
        target = polyak(target, actor, rate)
        info = {"q_loss": loss, "q_mean": q_mean, "grad_norm": optax.tree.norm(grads)}
        return (actor, target, opt_state, steps, buffer), info

    def update(self, state: IQLState) -> tuple[IQLState, dict[str, jax.Array]]:
        """One epsilon-greedy collection of ``num_envs * num_steps`` steps, then ``gradient_steps``
        gradient steps (none while the buffer holds fewer than ``learning_starts`` transitions)."""
        algo = self.algo
        key, collect_key, learn_key = jax.random.split(state.key, 3)
        epsilon = self.epsilon(state.update * algo.batch_steps)

        def act(k, obs, mask):
            action = self.policy.epsilon_greedy(k, self.q(state.params["actor"], obs), mask, epsilon)
            return action, action

        obs, env_state, batch, stats = collect(
            self.vec, act, state.obs, state.env_state, collect_key, algo.num_steps, False
        )
        buffer = self.buffer.add(state.buffer, jax.tree_util.tree_map(lambda x: jnp.swapaxes(x, 0, 1), batch))
        carry = (state.params["actor"], state.target, state.opt_state, state.steps, buffer)
        keys = jax.random.split(learn_key, algo.gradient_steps)

        def learn(carry):
            carry, info = jax.lax.scan(self.gradient_step, carry, keys)
            return carry, {k: v.mean() for k, v in info.items()}

        def wait(carry):
            return carry, {k: jnp.zeros(()) for k in ("q_loss", "q_mean", "grad_norm")}

        carry, metrics = jax.lax.cond(self.buffer.can_sample(buffer), learn, wait, carry)
        actor, target, opt_state, steps, buffer = carry
        update = state.update + 1
        metrics.update(stats.metrics(), epsilon=epsilon)
        metrics["env_steps"] = update * algo.batch_steps
        params = {**state.params, "actor": actor}
        return IQLState(params, target, opt_state, buffer, env_state, obs, key, update, steps), metrics


def build(config: Any, env: MultiAgentEnv, placement: Placement | None = None) -> IQL:
    """The IQL learner for ``config`` on world ``env`` (see :mod:`marlax.algos.base`)."""
    placement = placement or Placement()
    algo = config.algo
    policy, _ = from_config(config, env)
    check_network(policy, "iql")
    vec = VecEnv(NextActionMask(EpisodeStats(env)), algo.num_envs, sync_axis=placement.seed_axis)
    tx = optax.chain(optax.clip_by_global_norm(algo.max_grad_norm), optax.adam(algo.lr))
    return IQL(config, env, policy, vec, make_buffer(algo), tx, config.chunk_updates)


LEARNERS.register("iql", IQLConfig, build, "independent double DQN with epsilon-greedy exploration")
