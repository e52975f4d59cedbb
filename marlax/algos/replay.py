"""What the off-policy learners (:mod:`marlax.algos.sac`, :mod:`marlax.algos.iql`) share.

* :class:`OffPolicyConfig`: the fields of collection, replay and checkpointing.
* :class:`Transition`: one step of the team, ``[N, ...]`` per field, as the replay buffer holds it.
* :func:`make_buffer`: a flashbax item buffer of transitions, whose state is part of the learner's
  state (it lives on the device, inside the compiled chunk, and vmaps over seeds).
* :func:`collect`: ``num_steps`` steps of ``num_envs`` worlds with a behaviour function, as
  transitions ``[T, E, ...]`` and episode statistics.
* :class:`NextActionMask`: the action mask of the state a step reached, before any auto-reset (a
  truncated episode bootstraps from that state, whose mask the reset would otherwise lose).

One update collects ``num_envs * num_steps`` environment steps, adds them to the buffer and takes
``gradient_steps`` gradient steps on batches of ``batch_size`` transitions drawn uniformly from it;
no gradient step is taken while the buffer holds fewer than ``learning_starts`` transitions.

flashbax rather than a ring buffer written here: measured on this project's CPU (see
``docs/learners_offpolicy.md``), a hand-written ring buffer (a scatter to ``(ptr + i) % capacity``
and a gather of random rows) held the same bytes and was within the noise of flashbax's speed, so
the well-kept library is used.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import flashbax
import jax
import jax.numpy as jnp
from flax import struct

from marlax.algos.base import scan_updates
from marlax.envs.wrappers import VecEnv, Wrapper
from marlax.errors import MarlaxError
from marlax.fields import check, doc
from marlax.hostflags import LIBRARY_FUSION_FLAG


class OffPolicyLearner:
    """What the off-policy learners share: chunked updates and the optional buffer in checkpoints.

    A subclass has ``algo`` (an :class:`OffPolicyConfig`), ``update(state)`` and ``chunk_updates``;
    its state has a ``buffer`` field.
    """

    def update_chunk(self, state: Any, active: jax.Array | None = None) -> tuple[Any, dict]:
        """``chunk_updates`` updates in one ``lax.scan`` (see :func:`~marlax.algos.base.scan_updates`)."""
        return scan_updates(self.update, state, active, self.chunk_updates)

    def checkpointed(self, state: Any) -> Any:
        """Checkpoints hold the buffer only with ``algo.checkpoint_buffer``."""
        return state if self.algo.checkpoint_buffer else state.replace(buffer=None)

    def resumed(self, saved: Any, fresh: Any) -> Any:
        """A checkpoint without the buffer resumes with an empty one (refilled before updating)."""
        return saved if saved.buffer is not None else saved.replace(buffer=fresh.buffer)


@dataclasses.dataclass(frozen=True)
class OffPolicyConfig:
    """Fields every off-policy learner has."""

    name: str = doc("", "learner (see `marlax train --help` for every learner's section)")
    num_envs: int = doc(16, "parallel environments per seed")
    num_steps: int = doc(1, "steps per environment per update (collected before the gradient steps)")
    buffer_size: int = doc(100_000, "replay buffer capacity in team transitions, per seed")
    batch_size: int = doc(256, "transitions per gradient step")
    learning_starts: int = doc(1_000, "transitions in the buffer before the first gradient step")
    gradient_steps: int = doc(1, "gradient steps per update")
    gamma: float = doc(0.99, "discount factor")
    checkpoint_buffer: bool = doc(
        True,
        "save the replay buffer in checkpoints (exact resume); false: faster saves, and a resumed run "
        "refills the buffer to learning_starts before it updates again",
    )

    def __post_init__(self) -> None:
        check(self.num_envs >= 1, f"algo.num_envs must be >= 1, got {self.num_envs}")
        check(self.num_steps >= 1, f"algo.num_steps must be >= 1, got {self.num_steps}")
        check(self.batch_size >= 1, f"algo.batch_size must be >= 1, got {self.batch_size}")
        check(self.gradient_steps >= 1, f"algo.gradient_steps must be >= 1, got {self.gradient_steps}")
        check(0.0 <= self.gamma <= 1.0, f"algo.gamma must be in [0, 1], got {self.gamma}")
        check(
            self.buffer_size >= self.num_envs * self.num_steps,
            f"algo.buffer_size ({self.buffer_size}) must hold one update's steps, algo.num_envs * "
            f"algo.num_steps = {self.num_envs * self.num_steps}",
        )
        check(
            1 <= self.learning_starts <= self.buffer_size,
            f"algo.learning_starts must be in [1, algo.buffer_size = {self.buffer_size}], "
            f"got {self.learning_starts}",
        )

    @property
    def batch_steps(self) -> int:
        """Environment steps collected per update (``num_envs * num_steps``)."""
        return self.num_envs * self.num_steps

    def splits_over(self, shards: int, config: Any) -> bool:
        """Never data-parallel: each seed's buffer is one array (seeds are sharded instead)."""
        return False

    @property
    def cpu_chunk_options(self) -> dict[str, Any]:
        """XLA:CPU options of the training chunk (``train.xla_options`` overrides them): no
        YNNPACK fusions at all. A gradient step here multiplies matrices of a batch's rows (128 x
        3 agents) by 64-wide layers, where XLA's own dot kernels are faster than YNNPACK's, which
        the ``marlax`` command otherwise gives single dots (:mod:`marlax.hostflags`): measured on
        MASAC at BenchMARL's settings (``benchmarks/offpolicy_throughput.py``), 3.1 ms per gradient
        step instead of 4.2 ms and a chunk compiled in 7.5 s instead of 10.0 s; IQL on LBF's
        defaults (batch 256), 1.17 ms per update instead of 1.52 ms, compiled in 6.7 s instead of
        8.4 s. The kernels round differently, so results match the YNNPACK build to float
        rounding, not bit for bit (tested)."""
        return {LIBRARY_FUSION_FLAG: ""}


def check_network(policy: Any, learner: str) -> None:
    """Off-policy learners learn from single transitions of observations alone."""
    if policy.recurrent:
        raise MarlaxError(f"algo.name={learner} learns from single transitions: network.actor_gru must be 0")
    if policy.needs_entities:
        raise MarlaxError(
            f"algo.name={learner} replays observations only: choose a network kind that does not read "
            "the world's entities (e.g. network.kind=mlp)"
        )


@struct.dataclass
class Transition:
    """One team step: ``obs``/``next_obs [N, D]``, ``action [N]`` int32 or ``[N, A]`` (for SAC in
    ``[-1, 1]``, before the world's scaling), ``reward [N]``, ``terminated []`` (no bootstrap; a
    truncation bootstraps from ``next_obs``, the last observation before the reset),
    ``mask``/``next_mask [N, A]`` and, for a centralised critic, ``state``/``next_state [S]``
    (None otherwise)."""

    obs: jax.Array
    action: jax.Array
    reward: jax.Array
    next_obs: jax.Array
    terminated: jax.Array
    mask: jax.Array
    next_mask: jax.Array
    state: jax.Array | None = None
    next_state: jax.Array | None = None


class NextActionMask(Wrapper):
    """``info["next_action_mask"] [N, A]``: the mask of the state the step reached."""

    def step(self, key, state, actions):
        obs, state, reward, terminated, truncated, info = self.env.step(key, state, actions)
        return (
            obs,
            state,
            reward,
            terminated,
            truncated,
            {**info, "next_action_mask": self.env.action_mask(state)},
        )


def make_buffer(algo: OffPolicyConfig) -> Any:
    """A flashbax item buffer of ``algo.buffer_size`` transitions, sampling ``algo.batch_size``
    uniformly (with replacement) once it holds ``algo.learning_starts``; transitions are added as
    ``[T, E, ...]``."""
    return flashbax.make_item_buffer(
        max_length=algo.buffer_size,
        min_length=algo.learning_starts,
        sample_batch_size=algo.batch_size,
        add_sequences=True,
        add_batches=True,
    )


def example_transition(vec: VecEnv, obs: jax.Array, env_state: Any, action: jax.Array, central: bool):
    """A zero transition of one team step (the buffer's layout) from a batch ``obs [E, N, D]``."""
    mask = vec.action_mask(env_state)[0]
    state = vec.global_state(env_state)[0] if central else None
    zero = lambda x: None if x is None else jnp.zeros_like(x)  # noqa: E731
    return Transition(
        zero(obs[0]),
        zero(action),
        jnp.zeros(obs.shape[1]),
        zero(obs[0]),
        jnp.zeros((), bool),
        zero(mask),
        zero(mask),
        zero(state),
        zero(state),
    )


@struct.dataclass
class Collected:
    """Episode statistics of one collection: returns summed over agents of the episodes that ended,
    their count, and the mean team reward per step."""

    return_sum: jax.Array
    episodes: jax.Array
    reward: jax.Array

    def metrics(self) -> dict[str, jax.Array]:
        ret = jnp.where(self.episodes > 0, self.return_sum / jnp.maximum(self.episodes, 1.0), jnp.nan)
        return {"episode_return": ret, "episodes": self.episodes, "reward": self.reward}


def collect(
    vec: VecEnv,
    act: Callable[[jax.Array, jax.Array, jax.Array], tuple[jax.Array, jax.Array]],
    obs: jax.Array,
    env_state: Any,
    key: jax.Array,
    num_steps: int,
    central: bool,
) -> tuple[jax.Array, Any, Transition, Collected]:
    """``num_steps`` steps of the worlds in ``vec`` (built on :class:`NextActionMask` and
    :class:`~marlax.envs.wrappers.EpisodeStats`).

    ``act(key, obs [E, N, D], mask [E, N, A]) -> (stored action, world action)``. Returns the next
    ``obs`` and ``env_state``, the transitions ``[T, E, ...]`` and the episode statistics.
    """

    def step(carry, step_key):
        obs, env_state = carry
        act_key, env_key = jax.random.split(step_key)
        mask = vec.action_mask(env_state)
        state = vec.global_state(env_state) if central else None
        stored, action = act(act_key, obs, mask)
        next_obs, env_state, reward, terminated, _, info = vec.step(env_key, env_state, action)
        transition = Transition(
            obs,
            stored,
            reward,
            info["final_obs"],
            terminated,
            mask,
            info["next_action_mask"],
            state,
            info["final_global_state"] if central else None,
        )
        ended = info["episode_end"].astype(jnp.float32)
        stats = (info["episode_return"].sum(-1) * ended, ended, reward.sum(-1))
        return (next_obs, env_state), (transition, stats)

    (obs, env_state), (batch, (ret, ended, reward)) = jax.lax.scan(
        step, (obs, env_state), jax.random.split(key, num_steps)
    )
    return obs, env_state, batch, Collected(ret.sum(), ended.sum(), reward.mean())


def polyak(target: Any, online: Any, tau: float | jax.Array) -> Any:
    """``tau * online + (1 - tau) * target`` per leaf (``tau = 1``: a copy)."""
    return jax.tree_util.tree_map(lambda t, o: tau * o + (1.0 - tau) * t, target, online)
