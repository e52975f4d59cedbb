"""Any learner that trains by updates, trained under the backward curriculum.

:func:`build_learner` is what the experiment layer calls instead of
:func:`marlax.algos.build`: without ``curriculum.demos`` it is that call; with
them the learner is built on :class:`~marlax.curriculum.backward.CurriculumEnv`,
so the VecEnv it builds draws its episodes' starts from the demonstrations
(the curriculum's state rides in the learner's environment state, so it
checkpoints and resumes with it), and :class:`CurriculumLearner` wraps it to
apply the level rule after every update and report the curriculum's metrics.
Evaluation plays the world without the curriculum (``learner.env``).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp

from marlax import algos
from marlax.algos.base import Placement, scan_updates
from marlax.curriculum.backward import BackwardCurriculum, CurriculumEnv, CurriculumState
from marlax.curriculum.demos import Demos, load, record, script_actor
from marlax.envs.core import MultiAgentEnv
from marlax.errors import MarlaxError

METRICS = ("curriculum_level", "forward_share", "dist2goal", "backward_success")
"""Per update: the level ``t_i`` after it; the share of episode starts that were normal resets;
the start states' mean distance to the goal; the success rate of the episodes from
demonstrations that ended (NaN when none did)."""


def _is_rule(x: Any) -> bool:
    return isinstance(x, CurriculumState)


def find_rule(state: Any) -> CurriculumState:
    """The curriculum's state inside a learner's state."""
    found = [x for x in jax.tree_util.tree_leaves(state, is_leaf=_is_rule) if _is_rule(x)]
    if len(found) != 1:
        raise MarlaxError(f"the learner's state holds {len(found)} curriculum states, not one")
    return found[0]


def replace_rule(state: Any, rule: CurriculumState) -> Any:
    return jax.tree_util.tree_map(lambda x: rule if _is_rule(x) else x, state, is_leaf=_is_rule)


@dataclasses.dataclass
class CurriculumLearner:
    """``inner`` (built on the curriculum's world) with the level rule after each update; every
    other attribute is the inner learner's."""

    inner: Any
    env: MultiAgentEnv
    rule: BackwardCurriculum
    data_axis: str | None = None

    def __getattr__(self, name: str) -> Any:
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    @property
    def metric_names(self) -> tuple[str, ...]:
        return (*self.inner.metric_names, *METRICS)

    def init(self, key: jax.Array) -> Any:
        return self.inner.init(key)

    def update_chunk(self, state: Any, active: jax.Array | None = None) -> tuple[Any, dict[str, jax.Array]]:
        return scan_updates(self.update, state, active, self.inner.chunk_updates)

    def update(self, state: Any) -> tuple[Any, dict[str, jax.Array]]:
        state, metrics = self.inner.update(state)
        rule = find_rule(state)
        window = rule.window.sum(-1)  # [5]: since the last update (the first: since init)
        rule = rule.replace(window=jnp.zeros_like(rule.window))
        if self.data_axis is not None:
            window = jax.lax.psum(window, self.data_axis)
        starts, forward, dist, ended, succeeded = window[0], window[1], window[2], window[3], window[4]
        rule = self.rule.advance(rule, self.data_axis)
        ratio = lambda a, b: jnp.where(b > 0, a / jnp.maximum(b, 1.0), jnp.nan)  # noqa: E731
        metrics = {
            **metrics,
            "curriculum_level": rule.level.astype(jnp.float32),
            "forward_share": ratio(forward, starts),
            "dist2goal": ratio(dist, starts),
            "backward_success": ratio(succeeded, ended),
        }
        return replace_rule(state, rule), metrics


def check_world(env: MultiAgentEnv) -> None:
    """A one-line error unless ``env`` has a distance to its goal and a reset into a given state."""
    state = jax.eval_shape(env.reset, jax.random.PRNGKey(0))[1]
    jax.eval_shape(env.distance_to_goal, state)
    jax.eval_shape(env.start_from, state)


def run_demos(config: Any, env: MultiAgentEnv) -> Demos:
    """The run's demonstrations: the file ``curriculum.demos`` names, or ``curriculum.episodes``
    episodes recorded now by the script it names (from ``curriculum.demo_seed``, so a resumed run
    and every seed get the same ones)."""
    options = config.curriculum
    if options.script is None:
        return load(options.demos, config.env.id, config.env.options, env)
    key = jax.random.PRNGKey(options.demo_seed)
    actor = script_actor(env, options.script)
    return record(env, actor, options.episodes, key, config.env.id, config.env.options)


def build_learner(config: Any, env: MultiAgentEnv, placement: Placement | None = None) -> Any:
    """The learner ``config`` names on world ``env``, under the curriculum when ``config.curriculum``
    has demonstrations."""
    options = config.curriculum
    if not options.enabled:
        return algos.build(config, env, placement)
    placement = placement or Placement()
    check_world(env)
    demos = run_demos(config, env)
    rule = BackwardCurriculum(env, demos, options)
    inner = algos.build(config, CurriculumEnv(env, rule), placement)
    if not callable(getattr(inner, "update", None)):
        raise MarlaxError(
            f"curriculum: learner {config.algo.name!r} has no per-update step (update); the curriculum "
            "trains on-policy learners that update by updates"
        )
    return CurriculumLearner(inner, env, rule, placement.data_axis)
