"""IPPO in the PureJaxRL style of JaxMARL's baselines, the reference the training benchmark runs.

The design JaxMARL's feed-forward IPPO baseline for MPE follows, written out
compactly: one function ``train(key)`` holds the whole run (network
initialisation, the environment reset, and a ``lax.scan`` over updates, each a
rollout scan, GAE and a scan over epochs of minibatch gradient steps) and is
compiled as one program with ``jax.jit``. The environment is JaxMARL's own
(``jaxmarl.make``), wrapped in its ``MPELogWrapper`` for episode returns.

* one actor-critic network shared by all agents (flax): separate actor and
  critic MLPs of ``hidden`` x 2 units (tanh), orthogonal initialisation
  (gain sqrt 2 in the hidden layers, 0.01 on the logits, 1 on the value), a
  categorical policy (distrax);
* agents are folded into the batch: ``num_envs * num_agents`` actors, each
  agent's observation fed to the same network;
* PPO with GAE (JaxMARL's per-agent ``done`` ends both the bootstrap and the
  trace: the time limit counts as a terminal state), advantages standardised per
  minibatch, clipped ratio and clipped value loss, entropy bonus, global
  gradient-norm clipping and Adam whose learning rate anneals linearly to zero
  over the updates (optax);
* minibatches are a fresh permutation of all ``num_steps * num_actors``
  samples per epoch.

The only departure is in what the program returns: the mean episode return of
the episodes that ended in each update (the sum over agents, what marlax's
metrics report; ``MPELogWrapper`` scales each agent's logged return by the
agent count, so the mean over agents of its figure is that sum) and the mean
loss, instead of every step's ``info``, so neither side of the benchmark
writes out data the other does not.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, NamedTuple

import distrax
import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax.training.train_state import TrainState


@dataclasses.dataclass(frozen=True)
class Settings:
    """JaxMARL's IPPO baseline settings for MPE simple_spread (``ippo_ff_mpe``)."""

    env_name: str = "MPE_simple_spread_v3"
    num_envs: int = 16
    num_steps: int = 128
    total_steps: int = 1_000_000  # environment steps (of one copy each), as JaxMARL counts them
    update_epochs: int = 4
    num_minibatches: int = 4
    lr: float = 2.5e-4
    anneal_lr: bool = True
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_eps: float = 0.2
    ent_coef: float = 0.01
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    hidden: int = 64
    activation: str = "tanh"

    @property
    def num_updates(self) -> int:
        return self.total_steps // self.num_steps // self.num_envs

    @property
    def env_steps(self) -> int:
        """Environment steps the run takes (``num_updates * num_envs * num_steps``)."""
        return self.num_updates * self.num_envs * self.num_steps


class ActorCritic(nn.Module):
    """Separate actor and critic MLPs on one agent's observation."""

    num_actions: int
    hidden: int = 64
    activation: str = "tanh"

    @nn.compact
    def __call__(self, obs: jax.Array) -> tuple[distrax.Categorical, jax.Array]:
        act = nn.tanh if self.activation == "tanh" else nn.relu

        def dense(width: int, gain: float) -> nn.Dense:
            return nn.Dense(
                width, kernel_init=nn.initializers.orthogonal(gain), bias_init=nn.initializers.zeros
            )

        def mlp(x: jax.Array) -> jax.Array:
            for _ in range(2):
                x = act(dense(self.hidden, np.sqrt(2.0))(x))
            return x

        logits = dense(self.num_actions, 0.01)(mlp(obs))
        value = dense(1, 1.0)(mlp(obs))
        return distrax.Categorical(logits=logits), value[..., 0]


class Step(NamedTuple):
    """One rollout step of every actor (``[actors]`` or ``[actors, obs]``)."""

    obs: jax.Array
    action: jax.Array
    log_prob: jax.Array
    value: jax.Array
    reward: jax.Array
    done: jax.Array
    ended: jax.Array  # the step ended the actor's episode (MPELogWrapper's ``returned_episode``)
    episode_return: jax.Array  # MPELogWrapper's ``returned_episode_returns``


def to_actors(tree: dict[str, jax.Array], agents: list[str]) -> jax.Array:
    """``{agent: [envs, ...]}`` -> ``[agents * envs, ...]`` (agent-major, as the baseline stacks them)."""
    stacked = jnp.stack([tree[a] for a in agents])
    return stacked.reshape((-1,) + stacked.shape[2:])


def to_agents(x: jax.Array, agents: list[str]) -> dict[str, jax.Array]:
    """The inverse of :func:`to_actors`."""
    split = x.reshape((len(agents), -1) + x.shape[1:])
    return {a: split[i] for i, a in enumerate(agents)}


def make_train(settings: Settings) -> Callable[[jax.Array], tuple[Any, dict[str, jax.Array]]]:
    """``train(key) -> (final runner state, {"episode_return": [U], "loss": [U]})`` for one seed."""
    from jaxmarl import make
    from jaxmarl.wrappers.baselines import MPELogWrapper

    s = settings
    env = MPELogWrapper(make(s.env_name))
    agents = list(env.agents)
    num_actors = s.num_envs * env.num_agents
    samples = s.num_steps * num_actors
    if samples % s.num_minibatches:
        raise ValueError(f"{samples} samples per update do not split into {s.num_minibatches} minibatches")
    network = ActorCritic(env.action_space(agents[0]).n, s.hidden, s.activation)
    steps_per_update = s.update_epochs * s.num_minibatches

    def learning_rate(count: jax.Array) -> jax.Array:
        return s.lr * (1.0 - (count // steps_per_update) / s.num_updates)

    optimiser = optax.chain(
        optax.clip_by_global_norm(s.max_grad_norm),
        optax.adam(learning_rate if s.anneal_lr else s.lr, eps=1e-5),
    )

    def loss_fn(params: Any, batch: Step, advantages: jax.Array, targets: jax.Array) -> jax.Array:
        pi, value = network.apply(params, batch.obs)
        log_prob = pi.log_prob(batch.action)
        value_clipped = batch.value + jnp.clip(value - batch.value, -s.clip_eps, s.clip_eps)
        value_loss = (
            0.5 * jnp.maximum(jnp.square(value - targets), jnp.square(value_clipped - targets)).mean()
        )
        ratio = jnp.exp(log_prob - batch.log_prob)
        adv = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
        surrogate = jnp.minimum(ratio * adv, jnp.clip(ratio, 1.0 - s.clip_eps, 1.0 + s.clip_eps) * adv)
        return -surrogate.mean() + s.vf_coef * value_loss - s.ent_coef * pi.entropy().mean()

    def gae(steps: Step, last_value: jax.Array) -> tuple[jax.Array, jax.Array]:
        def back(carry, step):
            advantage, next_value = carry
            live = 1.0 - step.done
            delta = step.reward + s.gamma * next_value * live - step.value
            advantage = delta + s.gamma * s.gae_lambda * live * advantage
            return (advantage, step.value), advantage

        init = (jnp.zeros_like(last_value), last_value)
        _, advantages = jax.lax.scan(back, init, steps, reverse=True, unroll=16)
        return advantages, advantages + steps.value

    def rollout_step(carry, _):
        state, env_state, obs, key = carry
        key, act_key, step_key = jax.random.split(key, 3)
        actor_obs = to_actors(obs, agents)
        pi, value = network.apply(state.params, actor_obs)
        action = pi.sample(seed=act_key)
        log_prob = pi.log_prob(action)
        step_keys = jax.random.split(step_key, s.num_envs)
        obs, env_state, reward, done, info = jax.vmap(env.step)(
            step_keys, env_state, to_agents(action, agents)
        )
        step = Step(
            obs=actor_obs,
            action=action,
            log_prob=log_prob,
            value=value,
            reward=to_actors(reward, agents),
            done=to_actors(done, agents).astype(jnp.float32),
            ended=info["returned_episode"].T.reshape(-1),  # [envs, agents] -> agent-major actors
            episode_return=info["returned_episode_returns"].T.reshape(-1),
        )
        return (state, env_state, obs, key), step

    def minibatch_step(state: TrainState, batch: tuple[Step, jax.Array, jax.Array]):
        loss, grads = jax.value_and_grad(loss_fn)(state.params, *batch)
        return state.apply_gradients(grads=grads), loss

    def epoch(carry, _):
        state, batch, key = carry
        key, perm_key = jax.random.split(key)
        order = jax.random.permutation(perm_key, samples)
        flat = jax.tree_util.tree_map(lambda x: x.reshape((samples,) + x.shape[2:]), batch)
        minibatches = jax.tree_util.tree_map(
            lambda x: jnp.take(x, order, axis=0).reshape((s.num_minibatches, -1) + x.shape[1:]), flat
        )
        state, losses = jax.lax.scan(minibatch_step, state, minibatches)
        return (state, batch, key), losses

    def update(carry, _):
        carry, steps = jax.lax.scan(rollout_step, carry, None, s.num_steps)
        state, env_state, obs, key = carry
        _, last_value = network.apply(state.params, to_actors(obs, agents))
        advantages, targets = gae(steps, last_value)
        (state, _, key), losses = jax.lax.scan(
            epoch, (state, (steps, advantages, targets), key), None, s.update_epochs
        )
        ended = steps.ended.astype(jnp.float32)
        count = ended.sum()
        episode_return = jnp.where(count > 0, (steps.episode_return * ended).sum() / count, jnp.nan)
        return (state, env_state, obs, key), {"episode_return": episode_return, "loss": losses.mean()}

    def train(key: jax.Array):
        key, init_key, reset_key = jax.random.split(key, 3)
        params = network.init(init_key, jnp.zeros(env.observation_space(agents[0]).shape))
        state = TrainState.create(apply_fn=network.apply, params=params, tx=optimiser)
        obs, env_state = jax.vmap(env.reset)(jax.random.split(reset_key, s.num_envs))
        return jax.lax.scan(update, (state, env_state, obs, key), None, s.num_updates)

    return train
