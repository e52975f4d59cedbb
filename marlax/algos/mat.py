"""MAT, the Multi-Agent Transformer (Wen et al., 2022, "Multi-Agent Reinforcement Learning is a
Sequence Modeling Problem"): PPO over a transformer that decodes the agents' actions in order.

The network is :mod:`marlax.networks.mat` (``network.kind=mat``, which this learner requires):
an encoder over the team's observations whose encoding of each agent gives that agent's value,
and a decoder that emits agent ``i``'s action from the encodings and the actions of agents
``0..i-1``. Acting samples agent after agent inside the compiled rollout; training scores the
actions taken by teacher forcing under the decoder's causal masks.

Everything else is :class:`~marlax.algos.actor_critic.ActorCritic`'s PPO, unchanged: the
rollout, GAE(lambda) per agent, bootstrapping on truncation only, value normalisation, the
epochs of shuffled minibatches, data-parallel training and checkpoints. What MAT changes:

* The joint log-probability factorises over agents, ``log pi(a | o) = sum_i log pi(a_i | o,
  a_0..a_i-1)``, and, as in MAT's objective and code, each agent's factor gets its own clipped
  ratio with that agent's advantage; the loss averages over agents and steps.
* The value loss is the Huber loss (``algo.value_loss=huber``, delta ``algo.huber_delta``) of
  the clipped value update, as MAT's code uses; ``half_squared`` and ``squared`` remain.
* Values and the policy share the encoder (the value loss trains it too), so the parameters
  are ``{"actor": {"encoder", "decoder"}, "critic": {"value": the value head}}``.

Defaults are MAT's (its SMAC settings, paper appendix and code): Adam 5e-4 with eps 1e-5 and no
learning-rate decay, gamma 0.99, GAE lambda 0.95, clip 0.2, one minibatch, entropy 0.01, value
coefficient 1, gradient-norm clip 10, value normalisation on, Huber delta 10, 32 environments
of 100 steps per update (a 3,200-step batch); the network is one block of width 64 with one
head. Departures, where the paper is silent or the library decides:

* ``update_epochs = 10``: the paper uses 5, 10 or 15 by map, so one middle value is the default.
* Value normalisation is marlax's exact running mean and variance (``ValueNorm``), not MAT's
  exponential moving average (beta 0.99999); the clipped value update is taken in the
  normalised space of the current statistics.
* The Huber loss is the standard one (``optax.huber_loss``), symmetric in the error; MAT's code
  leaves negative errors beyond delta without a loss term, which reads as a slip.
* Advantages are standardised within each minibatch (as all of marlax's PPO); with the default
  single minibatch that is MAT's whole-batch standardisation.
* The agents are decoded in their index order every step (MAT's default; the paper also
  discusses shuffled orders, which are not implemented).
* Discrete actions only (with action masks); a world with continuous actions is a one-line
  error when the network is built. MAT's decentralised-actor variants (``dec_actor``) and
  encoding the global state instead of the observations are not implemented.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, Literal

import jax
import optax

from marlax.algos.actor_critic import ActorCritic, PPOConfig
from marlax.algos.actor_critic import build as build_actor_critic
from marlax.fields import check, doc
from marlax.registry import LEARNERS


@dataclasses.dataclass(frozen=True)
class MATConfig(PPOConfig):
    """MAT: PPO with per-agent clipped ratios over an autoregressive transformer (network.kind=mat)."""

    name: str = doc("mat", "learner (see `marlax train --help` for every learner's section)")
    critic: Literal["independent"] = doc(
        "independent", "MAT's values come from its encoder of the observations (no other critic)"
    )
    num_envs: int = doc(32, "parallel environments per seed (MAT's 32 rollout threads)")
    num_steps: int = doc(100, "steps per environment per update (MAT's episode length 100)")
    lr: float = doc(5e-4, "Adam learning rate (MAT's 5e-4)")
    anneal_lr: bool = doc(False, "anneal the learning rate linearly to zero (MAT does not)")
    vf_coef: float = doc(1.0, "value loss coefficient (MAT's 1)")
    max_grad_norm: float = doc(10.0, "global gradient-norm clip (MAT's 10)")
    normalize_values: bool = doc(True, "learn values of running-normalised returns (MAT's value norm)")
    value_loss: Literal["huber", "half_squared", "squared"] = doc(
        "huber", "value loss: Huber with delta algo.huber_delta (MAT's), 0.5 * error^2, or error^2"
    )
    huber_delta: float = doc(10.0, "delta of the Huber value loss (MAT's 10)")
    update_epochs: int = doc(10, "epochs over each batch (MAT's paper: 5, 10 or 15 by map)")
    num_minibatches: int = doc(1, "minibatches per epoch (MAT's 1)")

    def __post_init__(self) -> None:
        super().__post_init__()
        check(self.huber_delta > 0, f"algo.huber_delta must be > 0, got {self.huber_delta}")

    def check_with(self, config: Any) -> None:
        """MAT acts through its own transformer."""
        kind = config.network.kind
        check(
            kind == "mat", f"algo.name=mat needs network.kind=mat (its transformer), got network.kind={kind}"
        )
        super().check_with(config)


class MAT(ActorCritic):
    """:class:`~marlax.algos.actor_critic.ActorCritic` with MAT's value loss; the policy
    (:class:`~marlax.networks.mat.MATPolicy`) does the sequential acting and the teacher forcing."""

    def value_error(self, error: jax.Array) -> jax.Array:
        if self.algo.value_loss == "huber":
            return optax.huber_loss(error, delta=self.algo.huber_delta)
        return super().value_error(error)


build = functools.partial(build_actor_critic, learner=MAT)

LEARNERS.register(
    "mat", MATConfig, build, "MAT: PPO over the Multi-Agent Transformer, actions decoded agent by agent"
)
