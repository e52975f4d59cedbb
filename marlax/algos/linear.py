"""The episodic online loop the sim-to-real paper's linear methods share.

The linear methods (:mod:`marlax.algos.linear_q`: ``central_q`` and
``hysteretic_q``; :mod:`marlax.algos.maac`: ``maac``) learn online: every
environment step is followed by one update of the weights from that step's
transition, as in the paper, not from a batch. Here one *update* of the runner
is one episode:

* each of the ``num_envs`` copies of the world (per seed) starts a fresh
  episode and plays it to its end: a terminal state, the world's own time
  limit, or ``episode_steps`` steps (a truncation, which bootstraps);
* after every step the method updates its weights from the transitions of the
  copies still playing, averaged over them (``num_envs = 1``, the default, is
  the paper's single stream of experience);
* the loop is a ``lax.while_loop`` that stops when every copy has finished, so
  an update costs the steps it really takes; all its random numbers (the
  exploration coins, Gumbel noise for sampling and the world's keys) are drawn
  before the loop for its ``episode_steps`` steps.

So ``train.total_steps`` buys ``total_steps // (num_envs * episode_steps)``
episodes per copy (``batch_steps`` is the most steps an update can take): with
the defaults, ``train.total_steps = 100000`` is the paper's 1000 episodes. The
``env_steps`` metric counts the steps really taken; ``eval.csv`` rows, which
the runner writes from the update count, count ``batch_steps`` per update.

Metrics per update (means over the copies): ``episode_return`` (summed over
agents, the project's convention), ``team_return`` (the mean over agents: the
team's reward when it is shared, i.e. the paper's sum of rewards of an
episode), ``episode_length``, ``td_error`` (mean ``|delta|`` over the episode's
steps), the fraction of episodes in which each boolean scalar the world reports
in ``info`` was true (``success``, ``collision`` on ``base_goal-v0``), each
method's own, and ``env_steps``.

The learners do not split a seed over devices (their updates are per step and
tiny); several seeds are vmapped or sharded by the runner as for any learner.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, ClassVar, Protocol

import jax
import jax.numpy as jnp
from flax import struct

from marlax.algos.base import scan_updates
from marlax.envs.core import MultiAgentEnv
from marlax.errors import MarlaxError
from marlax.fields import check, doc
from marlax.networks.linear import LinearNetwork
from marlax.networks.policy import Policy, from_config


@dataclasses.dataclass(frozen=True)
class LinearLearnerConfig:
    """Fields every linear learner has."""

    joint_policy: ClassVar[bool] = False  # the network form it trains (network.joint)

    name: str = doc("", "learner (see `marlax train --help` for every learner's section)")
    num_envs: int = doc(
        1,
        "world copies per seed, each playing one episode per update; their per-step updates are "
        "averaged (1: the paper's single stream)",
    )
    episode_steps: int = doc(
        100, "most steps of an episode (the world's own limit may end it sooner; truncation bootstraps)"
    )
    gamma: float = doc(0.99, "discount factor (Table 2)")

    def __post_init__(self) -> None:
        check(self.num_envs >= 1, f"algo.num_envs must be >= 1, got {self.num_envs}")
        check(self.episode_steps >= 1, f"algo.episode_steps must be >= 1, got {self.episode_steps}")
        check(0.0 <= self.gamma <= 1.0, f"algo.gamma must be in [0, 1], got {self.gamma}")

    @property
    def batch_steps(self) -> int:
        """The most environment steps an update (one episode per copy) takes."""
        return self.num_envs * self.episode_steps

    def check_with(self, config: Any) -> None:
        """The learner trains a linear policy of its own form."""
        kind = getattr(config.network, "kind", "")
        joint = "true" if self.joint_policy else "false"
        check(
            kind == "linear" and bool(getattr(config.network, "joint", False)) == self.joint_policy,
            f"algo.name={self.name} trains a linear policy: set network.kind=linear network.joint={joint} "
            f"(got network.kind={kind}"
            + (f" network.joint={config.network.joint})" if kind == "linear" else ")"),
        )

    def splits_over(self, shards: int, config: Any) -> bool:
        """Never: an update is a stream of per-step updates, not a batch to split."""
        return False


@dataclasses.dataclass(frozen=True)
class EpsilonConfig:
    """The epsilon-soft exploration of the Q-learners (Table 2: epsilon decreasing slowly from 0.8
    to 0.1; the paper gives no schedule, so it decays linearly over ``epsilon_episodes``)."""

    epsilon_start: float = doc(0.8, "probability of a uniformly random action in the first episode")
    epsilon_end: float = doc(0.1, "probability of a uniformly random action once the decay is over")
    epsilon_episodes: int = doc(
        1000,
        "episodes over which epsilon falls linearly from epsilon_start to epsilon_end (the paper's 1000)",
    )

    def check_epsilon(self) -> None:
        for name in ("epsilon_start", "epsilon_end"):
            value = getattr(self, name)
            check(0.0 <= value <= 1.0, f"algo.{name} must be in [0, 1], got {value}")
        check(self.epsilon_episodes >= 1, f"algo.epsilon_episodes must be >= 1, got {self.epsilon_episodes}")

    def epsilon(self, episode: jax.Array) -> jax.Array:
        """``[]`` epsilon of the episode with index ``episode`` (0 first)."""
        fraction = jnp.minimum(episode / self.epsilon_episodes, 1.0)
        return self.epsilon_start + (self.epsilon_end - self.epsilon_start) * fraction


@struct.dataclass
class Transition:
    """One step of ``E`` world copies.

    Attributes:
        obs, next_obs: ``[E, N, D]`` the policy's inputs (the agent id appended where the scheme
            asks) before and after the step.
        mask, next_mask: ``[E, N, A]`` the actions each agent has, before and after.
        action: ``[E, N]`` int32.
        reward: ``[E, N]``.
        terminated: ``[E]`` bool: no bootstrap from ``next_*`` (truncation bootstraps).
        state, next_state: the world states ``[E, ...]`` (for features the observation lacks).
    """

    obs: jax.Array
    mask: jax.Array
    action: jax.Array
    reward: jax.Array
    terminated: jax.Array
    next_obs: jax.Array
    next_mask: jax.Array
    state: Any
    next_state: Any


@struct.dataclass
class Noise:
    """Random numbers of one step, drawn before the episode's loop: ``coin [E, N]`` uniform in
    ``[0, 1)`` (epsilon tests), ``gumbel [E, N, A]`` standard Gumbel (sampling)."""

    coin: jax.Array
    gumbel: jax.Array


class Method(Protocol):
    """What distinguishes one linear learner: how it acts and how one transition updates it.

    ``learn`` gets per-copy weights ``[E]`` (1 / the number of copies still playing, 0 for
    finished ones) and returns the new parameters and extras and ``|delta| [E]``.
    """

    metric_names: tuple[str, ...]

    def init_extra(self) -> dict[str, jax.Array]: ...

    def act(
        self, params: Any, extra: dict, obs: jax.Array, mask: jax.Array, noise: Noise, episode: jax.Array
    ) -> jax.Array: ...

    def learn(
        self, params: Any, extra: dict, batch: Transition, weight: jax.Array
    ) -> tuple[Any, dict, jax.Array]: ...

    def metrics(self, episode: jax.Array) -> dict[str, jax.Array]: ...


@struct.dataclass
class LinearState:
    """A linear learner's whole training state (one seed).

    Attributes:
        params: the policy's parameters ``{"actor": {"w": [K, A, D], ...}, "critic": {}}``.
        extra: what the method keeps beside the policy (MAAC's critic weights ``[C + 1]``).
        key: PRNG key.
        update: ``[]`` int32 episodes played per copy.
        env_steps: ``[]`` int32 environment steps taken per seed.
    """

    params: Any
    extra: dict
    key: jax.Array
    update: jax.Array
    env_steps: jax.Array


def masked_argmax(values: jax.Array, mask: jax.Array) -> jax.Array:
    """``argmax`` over the last axis among the actions ``mask`` allows (int32)."""
    return jnp.argmax(jnp.where(mask, values, -jnp.inf), axis=-1).astype(jnp.int32)


def masked_max(values: jax.Array, mask: jax.Array) -> jax.Array:
    """The largest value over the last axis among the actions ``mask`` allows."""
    return jnp.max(jnp.where(mask, values, -jnp.inf), axis=-1)


def weighted_grad(fn: Callable[[Any], jax.Array], params: Any, coef: jax.Array) -> Any:
    """``sum_b coef_b * grad fn(params)_b`` for ``fn(params) -> [B]`` (``coef`` is not differentiated):
    the semi-gradient steps ``alpha * delta * grad q`` of a batch in one backward pass."""
    coef = jax.lax.stop_gradient(coef)
    return jax.grad(lambda p: jnp.sum(coef * fn(p)))(params)


def add_scaled(params: Any, grads: Any, scale: float = 1.0) -> Any:
    """``params + scale * grads`` leaf by leaf."""
    return jax.tree_util.tree_map(lambda p, g: p + scale * g, params, grads)


@dataclasses.dataclass
class EpisodicLearner:
    """One update = one episode per world copy with per-step updates (see the module docstring)."""

    config: Any
    env: MultiAgentEnv
    policy: Policy
    method: Method
    chunk_updates: int
    flags: tuple[str, ...]
    metric_names: tuple[str, ...]
    finite_metrics: tuple[str, ...] = ("td_error",)

    @property
    def network(self) -> LinearNetwork:
        return self.policy.network  # type: ignore[return-value]

    def init(self, key: jax.Array) -> LinearState:
        param_key, key = jax.random.split(key)
        zero = jnp.zeros((), jnp.int32)
        return LinearState(self.policy.init(param_key), self.method.init_extra(), key, zero, zero)

    def update(self, state: LinearState) -> tuple[LinearState, dict[str, jax.Array]]:
        algo = self.config.algo
        env, policy, method = self.env, self.policy, self.method
        e, n, a, steps = algo.num_envs, env.spec.num_agents, env.spec.action_dim, algo.episode_steps
        key, reset_key, coin_key, gumbel_key, step_key = jax.random.split(state.key, 5)
        obs, env_state = jax.vmap(env.reset)(jax.random.split(reset_key, e))  # [E, N, D]
        # Every random number of the episode's steps in a few large draws (see the module docstring).
        coins = jax.random.uniform(coin_key, (steps, e, n))
        gumbels = jax.random.gumbel(gumbel_key, (steps, e, n, a))
        step_keys = jax.random.split(step_key, steps * e).reshape(steps, e, -1)
        episode = state.update

        def body(carry):
            t, obs, env_state, alive, params, extra, ret, length, td_sum, flags = carry
            mask = jax.vmap(env.action_mask)(env_state)  # [E, N, A]
            x = policy.with_id(obs)
            noise = Noise(coins[t], gumbels[t])
            action = method.act(params, extra, x, mask, noise, episode)  # [E, N]
            next_obs, next_state, reward, terminated, truncated, info = jax.vmap(env.step)(
                step_keys[t], env_state, action
            )
            batch = Transition(
                x,
                mask,
                action,
                reward,
                terminated,
                policy.with_id(next_obs),
                jax.vmap(env.action_mask)(next_state),
                env_state,
                next_state,
            )
            live = alive.astype(jnp.float32)
            weight = live / jnp.maximum(live.sum(), 1.0)
            params, extra, td = method.learn(params, extra, batch, weight)
            ret = ret + reward * live[:, None]
            length = length + alive.astype(jnp.int32)
            td_sum = td_sum + td * live
            flags = {k: flags[k] | (info[k] & alive) for k in flags}
            ended = terminated | truncated | (t + 1 >= steps)
            return t + 1, next_obs, next_state, alive & ~ended, params, extra, ret, length, td_sum, flags

        def cond(carry):
            return (carry[0] < steps) & carry[3].any()

        init = (
            jnp.zeros((), jnp.int32),
            obs,
            env_state,
            jnp.ones((e,), bool),
            state.params,
            state.extra,
            jnp.zeros((e, n), jnp.float32),
            jnp.zeros((e,), jnp.int32),
            jnp.zeros((e,), jnp.float32),
            {k: jnp.zeros((e,), bool) for k in self.flags},
        )
        _, _, _, _, params, extra, ret, length, td_sum, flags = jax.lax.while_loop(cond, body, init)
        env_steps = state.env_steps + length.sum()
        metrics = {
            "episode_return": ret.sum(-1).mean(),
            "team_return": ret.mean(-1).mean(),
            "episode_length": length.mean().astype(jnp.float32),
            "td_error": (td_sum / jnp.maximum(length, 1)).mean(),
            **{k: v.astype(jnp.float32).mean() for k, v in flags.items()},
            **method.metrics(episode),
            "env_steps": env_steps,
        }
        return LinearState(params, extra, key, state.update + 1, env_steps), metrics

    def update_chunk(self, state: LinearState, active: jax.Array) -> tuple[LinearState, dict[str, jax.Array]]:
        return scan_updates(self.update, state, active, self.chunk_updates)


def boolean_flags(env: MultiAgentEnv) -> tuple[str, ...]:
    """The boolean scalars ``env.step`` reports in ``info`` (episode bookkeeping excluded)."""
    key = jax.random.PRNGKey(0)
    _, state = jax.eval_shape(env.reset, key)
    actions = jax.ShapeDtypeStruct((env.spec.num_agents,), jnp.int32)
    info = jax.eval_shape(env.step, key, state, actions)[-1]
    return tuple(
        k
        for k, v in info.items()
        if v.ndim == 0 and v.dtype == bool and not k.startswith(("episode_", "final_"))
    )


def build_episodic(
    config: Any, env: MultiAgentEnv, make_method: Callable[[Any, Policy], Method]
) -> EpisodicLearner:
    """The episodic learner of ``config.algo`` on ``env`` with the method ``make_method(config, policy)``."""
    if not env.spec.discrete:
        raise MarlaxError(
            f"algo.name={config.algo.name} needs discrete actions; {env.spec.name} has continuous ones"
        )
    policy, _ = from_config(config, env)
    method = make_method(config, policy)
    flags = boolean_flags(env)
    names = ("episode_return", "team_return", "episode_length", "td_error", *flags, *method.metric_names)
    return EpisodicLearner(config, env, policy, method, config.chunk_updates, flags, (*names, "env_steps"))
