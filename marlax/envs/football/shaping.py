"""The BMRL paper's reward shaping (its section 4.3) for ``football-v0``: one world option per term.

``marlax.make("football-v0", shaping=["possession", "score", "out", "passes", "position"])`` adds
the named terms to the reward; each term's coefficient is its own option (defaults: the paper's
numbers; all are magnitudes, non-negative, the sign is the term's). Every term is a team reward:
each agent gets the same value. Terms, from the state before the step and after it:

* ``possession``: ``+possession_gain`` (0.02) when the left team gains the ball, ``-possession_loss``
  (0.01) when it loses it. The team in possession is the carrier's, or while the ball is free the
  team that touched it last; changes in play count (tackles, interceptions, a free ball taken), the
  restarts after a goal or the ball leaving play do not (the score and out terms cover those).
* ``score``: ``+score_for`` (5) when the left team scores, ``-score_against`` (1) when it concedes.
  It replaces the world's +1 / -1 scoring term: the reward is this term (instead of the +1 / -1),
  plus the checkpoint reward when ``rewards="scoring,checkpoints"``, plus the other terms.
* ``out``: ``-out_penalty`` (0.02) per agent when the left team touched the ball last before it left
  play (a goal is not out). The paper gives no sign; a penalty for sending the ball out is ours.
* ``passes``: ``+pass_forward`` (0.2) for a completed forward pass, ``+pass_backward`` (0.05) for a
  backward one: a left player takes the ball from a left teammate's long, high or short pass (no one
  touched it between). Forward: the ball is taken at a larger ``x`` (nearer the opponent goal) than
  it was kicked from; otherwise backward.
* ``yellow``: ``+yellow_coef`` (0.05) times (the opponents' cards - ours). This world models no cards,
  so the term is always 0; accepted so that configs written for GRF run.
* ``position``: the ball after the step, in GRF's coordinates: inside a penalty box
  (``|x| > BOX_X = 1 - 16.5 / 52.5 ~ 0.686`` and ``|y| < BOX_Y = 20.16 / 52.5 ~ 0.384``, the box the
  keepers use) ``+box_reward`` (0.002) in the opponent's (``x > 0``), ``-box_reward`` in ours; near a
  goal outside the box (``NEAR_GOAL_X = 0.5 < |x|``) ``+-near_goal_reward`` (0.001); else (``|x| <=
  0.5``, around the half line) 0.

``info["shaping_<term>"]`` is each named term's reward this step summed over the agents (metric kind
``total``: its episode total is the term's team return), ``info["unshaped_reward"]`` the world's
reward without shaping (scoring, and checkpoints if chosen) summed over the agents, so the plain
score stays a metric. With ``shaping`` empty (the default) the world's outputs are unchanged.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from marlax.envs.football import constants as C
from marlax.errors import MarlaxError

TERMS = ("possession", "score", "out", "passes", "yellow", "position")
COEFFICIENTS = {
    "possession_gain": 0.02,
    "possession_loss": 0.01,
    "score_for": 5.0,
    "score_against": 1.0,
    "out_penalty": 0.02,
    "pass_forward": 0.2,
    "pass_backward": 0.05,
    "yellow_coef": 0.05,
    "box_reward": 0.002,
    "near_goal_reward": 0.001,
}
NEAR_GOAL_X = 0.5  # outside the boxes, |x| beyond this is "close to a goal"; within it, near the half line
PASS_KINDS = (C.LONG_PASS, C.HIGH_PASS, C.SHORT_PASS)


def check(terms, coefficients: dict[str, float]) -> tuple[str, ...]:
    """The shaping terms as a tuple, checked (one-line :class:`MarlaxError`s), with their coefficients."""
    if isinstance(terms, str):
        terms = [t for t in terms.split(",") if t.strip()]
    terms = tuple(str(t).strip() for t in terms)
    for term in terms:
        if term not in TERMS:
            raise MarlaxError(f"football: unknown shaping term {term!r}; allowed: {', '.join(TERMS)}")
    if len(set(terms)) != len(terms):
        raise MarlaxError(f"football: shaping names a term twice: {list(terms)}")
    for name, value in coefficients.items():
        if not float(value) >= 0.0:
            raise MarlaxError(f"football: {name} must be non-negative (the term sets the sign), got {value}")
    return terms


def team_of(state, team: jax.Array) -> jax.Array:
    """``[]`` the team in possession: the carrier's, or the last to touch a free ball (-1 nobody)."""
    return jnp.where(state.owner >= 0, team[jnp.maximum(state.owner, 0)], state.last_touch)


def terms(
    chosen: tuple[str, ...],
    coef: dict[str, float],
    team: jax.Array,
    before,
    played,
    after,
    goal: jax.Array,
    out: jax.Array,
    completed: jax.Array,
    forward: jax.Array,
) -> dict[str, jax.Array]:
    """``{term: []}`` each chosen term's reward per agent this step.

    ``before``: the state before the step; ``played``: after the physics, before any restart;
    ``after``: the step's result; ``goal``, ``out``: the physics' events; ``completed``,
    ``forward``: a left player took a left teammate's pass this step, and it went forward.
    """
    f = jnp.float32
    out_terms: dict[str, jax.Array] = {}
    for term in chosen:
        if term == "possession":
            had, has = team_of(before, team), team_of(played, team)
            gained, lost = (has == 0) & (had != 0), (had == 0) & (has == 1)
            value = coef["possession_gain"] * gained.astype(f) - coef["possession_loss"] * lost.astype(f)
        elif term == "score":
            value = coef["score_for"] * (goal == 0).astype(f) - coef["score_against"] * (goal == 1).astype(f)
        elif term == "out":
            value = -coef["out_penalty"] * ((out > 0) & (played.last_touch == 0)).astype(f)
        elif term == "passes":
            value = jnp.where(
                completed, jnp.where(forward, coef["pass_forward"], coef["pass_backward"]), 0.0
            ).astype(f)
        elif term == "yellow":
            value = coef["yellow_coef"] * jnp.zeros((), f)  # no cards in this world
        else:  # position
            x, y = after.ball_pos[0], after.ball_pos[1]
            side = jnp.sign(x)
            box = (jnp.abs(x) > C.BOX_X) & (jnp.abs(y) < C.BOX_Y)
            near = (jnp.abs(x) > NEAR_GOAL_X) & ~box
            value = side * jnp.where(box, coef["box_reward"], jnp.where(near, coef["near_goal_reward"], 0.0))
        out_terms[term] = jnp.asarray(value, f)
    return out_terms
