"""The built-in AI: pure-JAX scripts for every player of either team, with a skill in ``[0, 1]``.

:func:`script_actions` decides GRF actions ``[P]`` for all players at once. Each player reasons in
its own team's frame (attacking ``+x``; the right team's view is the pitch turned around) and its
moves are turned back into global action ids, so the same script plays either team: the right
team against the agents, the left team's players the agents do not control, or the whole left
team (demonstrations, the benchmark's "built-in AI" policy).

Roles:

* keeper: holds the goal line at the ball's side, rushes a loose ball in its box when nearest,
  clears a ball it holds with a long pass;
* the team without the ball (or a loose ball): the nearest outfield player presses (runs at where
  the ball will be, sprinting when far, slides when close; a player who
  just kicked leaves a loose ball to the others), the second nearest marks (stands
  between the ball and its goal, cutting the lane), the others keep a compact shape shifted toward
  the ball, defenders goal-side of it;
* the team with the ball: the carrier shoots in range, passes short under pressure when a
  teammate is open, else dribbles toward goal away from nearby defenders (sprinting when free);
  the others run into support positions ahead of the ball, spread across the pitch;
* restarts: the taker passes after two steps (a keeper's goal kick is a long pass).

``difficulty`` (GRF's ``right_team_difficulty``; easy 0.05, hard 0.95) sets how sharp the script
is: a player hesitates (``idle``, which keeps its last sticky action) with probability
``0.4 * (1 - difficulty)`` per step, presses at a sprint more often, slides more, and shoots from
farther (``0.2 + 0.1 * difficulty``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from marlax.envs.football import constants as C
from marlax.envs.football.ops import argmax, pick, planar_dot, planar_norm, planar_norm2
from marlax.envs.football.types import FootballState, Teams

BIG = 1e9


def _move_action(
    target_vec: jax.Array, team: jax.Array, stop: jax.Array, state: FootballState, want_sprint: jax.Array
) -> jax.Array:
    """``[P]`` the action that runs each player along ``target_vec [P, 2]`` (own frame).

    It stops (``release_direction``) where ``stop``, sets a new direction where it changes, then
    toggles sprint to ``want_sprint``, and otherwise repeats the direction.
    """
    own = 1 + argmax(planar_dot(target_vec, jnp.asarray(C.DIRECTIONS[1:])))  # the closest bearing
    glob = jnp.where(team == 1, jnp.asarray(C.MIRRORED_DIRECTION)[own], own)
    toggle = jnp.where(want_sprint, C.SPRINT, C.RELEASE_SPRINT)
    moving = jnp.where(glob != state.direction, glob, jnp.where(want_sprint != state.sprint, toggle, glob))
    halt = jnp.where(state.direction != 0, C.RELEASE_DIRECTION, C.IDLE)
    return jnp.where(stop, halt, moving).astype(jnp.int32)


def script_actions(
    key: jax.Array | None,
    state: FootballState,
    teams: Teams,
    difficulty: jax.Array | None = None,
    noise: jax.Array | None = None,
) -> jax.Array:
    """``[P]`` GRF actions (global frame) of the built-in AI for every player.

    ``difficulty`` ``[P]`` (or a scalar) is each player's skill; by default its team's
    (``teams.difficulty``). The script's randomness is ``noise [3, P]`` (uniform in ``[0, 1)``),
    drawn from ``key`` when not given.
    """
    p = teams.num_players
    skill = jnp.broadcast_to(
        jnp.asarray(teams.difficulty if difficulty is None else difficulty, jnp.float32), (p,)
    )
    team = jnp.asarray(teams.team)
    role = jnp.asarray(teams.role)
    keeper = jnp.asarray(teams.keeper)
    sign = jnp.asarray(teams.sign)[:, None]
    idx = jnp.arange(p)
    if noise is None:
        noise = jax.random.uniform(key, (3, p))

    pos = state.pos * sign  # [P, 2] own frame
    ball = state.ball_pos[None, :2] * sign  # [P, 2]: the ball as each player's team sees it
    ball_vel = state.ball_vel[None, :2] * sign
    home = jnp.asarray(teams.home) * sign
    owner = state.owner
    owner_team = jnp.where(owner >= 0, team[jnp.maximum(owner, 0)], -1)
    has = (idx == owner) & (owner >= 0)
    we_have = owner_team == team
    restart = state.game_mode != C.NORMAL

    same = team[:, None] == team[None, :]
    opp = ~same
    gap2 = planar_norm2(state.pos[:, None, :] - state.pos[None, :, :])  # [P, P] squared distances
    # Pairwise reductions run over the leading axis, so that the batched loops stay contiguous
    # along the players they produce (gap2 and opp are symmetric).
    pressure = jnp.sqrt(jnp.min(jnp.where(opp, gap2, BIG), axis=0))  # [P] the nearest opponent
    d_ball = planar_norm(pos - ball)

    # Who chases: outfield players ranked by distance to where the ball is going.
    lead = jnp.minimum(d_ball / 0.015, 12.0)[:, None]
    pred = ball + ball_vel * lead
    d_pred = planar_norm(pos - pred)
    d_pred = jnp.where(state.cooldown > 0, BIG, d_pred)  # a passer leaves its pass to the others
    outfield = ~keeper
    closer = (  # [j, i]: j is nearer than i (ties to the lower index)
        same
        & outfield[:, None]
        & (
            (d_pred[:, None] < d_pred[None, :])
            | ((d_pred[:, None] == d_pred[None, :]) & (idx[:, None] < idx[None, :]))
        )
    )
    rank = jnp.sum(closer, axis=0)
    chaser = outfield & (rank == 0) & ~we_have
    marker = outfield & (rank == 1) & (owner_team == 1 - team)
    defender = (role == C.CB) | (role == C.LB) | (role == C.RB) | (role == C.DM)

    bx, by = ball[:, 0], ball[:, 1]
    shape_x = jnp.where(
        defender, jnp.minimum(0.5 * home[:, 0] + 0.5 * bx - 0.1, bx - 0.1), 0.5 * home[:, 0] + 0.5 * bx - 0.05
    )
    shape = jnp.stack([shape_x, 0.7 * home[:, 1] + 0.3 * by], -1)
    support_x = jnp.where(defender, 0.5 * home[:, 0] + 0.5 * bx - 0.1, 0.3 * home[:, 0] + 0.7 * bx + 0.12)
    support = jnp.stack([support_x, jnp.clip(1.2 * home[:, 1] + 0.2 * by, -0.38, 0.38)], -1)
    own_goal = jnp.asarray([-1.0, 0.0])
    mark = ball + (own_goal - ball) * 0.3
    target = jnp.where(we_have[:, None], support, shape)
    target = jnp.where(marker[:, None], mark, target)
    target = jnp.where(chaser[:, None] & ~restart, pred, target)
    target = target.at[:, 0].set(jnp.clip(target[:, 0], -0.97, 0.9))

    in_box = (bx < -C.BOX_X) & (jnp.abs(by) < C.BOX_Y)
    nearest_to_ball = jnp.min(jnp.where(same, d_ball[None, :], BIG), axis=1) >= d_ball
    rush = keeper & in_box & ~we_have & nearest_to_ball & (d_ball < 0.25) & ~restart
    guard = jnp.stack([jnp.full((p,), -0.96), jnp.clip(0.35 * by, -0.035, 0.035)], -1)
    target = jnp.where(keeper[:, None], jnp.where(rush[:, None], pred, guard), target)

    to_target = target - pos
    far = planar_norm(to_target)
    sprint_roll = noise[1] < 0.3 + 0.7 * skill
    want_sprint = jnp.where(chaser | rush, (far > 0.04) & sprint_roll, far > 0.15)
    actions = _move_action(to_target, team, far < 0.012, state, want_sprint)

    slide_roll = noise[2] < 0.02 + 0.15 * skill
    slide = chaser & (owner_team == 1 - team) & (d_ball < 0.8 * C.SLIDE_DIST) & slide_roll & (state.stun == 0)
    actions = jnp.where(slide, C.SLIDING, actions)

    # The carrier: only the player on the ball needs its dribble and pass reasoning, so it is
    # worked out from that one player's view ([P] and [P, 8] rather than [P, P] and [P, P, 8]).
    c = jnp.maximum(owner, 0)
    mine = team == pick(team, c)
    to_goal = jnp.asarray([1.0, 0.0]) - pos
    dist_goal = planar_norm(to_goal)
    rel = (state.pos - pick(state.pos, c)) * pick(sign, c)  # [P, 2] every player seen from the carrier
    gap_c = planar_norm(rel)
    rel_u = rel / jnp.maximum(gap_c, 1e-9)[:, None]
    dirs = jnp.asarray(C.DIRECTIONS[1:])  # [8, 2]
    danger = jnp.where(mine, 0.0, jnp.clip(0.15 - gap_c, 0.0, None) / 0.15 * 2.0)  # [P]
    toward = planar_dot(rel_u, dirs)  # [P, 8]
    pos_c = pick(pos, c)
    goal_c = pick(to_goal, c) / jnp.maximum(pick(dist_goal, c), 1e-9)
    value = planar_dot(goal_c, dirs) - jnp.sum(danger[:, None] * jnp.maximum(toward, 0.0), axis=0)  # [8]
    edge = jnp.abs(pos_c[1] + dirs[:, 1] * 0.06) > 0.38
    best = argmax(value - 2.0 * edge)
    dribble_vec = jnp.broadcast_to(pick(dirs, best), (p, 2))
    dribble = _move_action(dribble_vec, team, jnp.zeros((p,), jnp.bool_), state, pressure > 0.1)
    open_mate = mine & (idx != c) & (pressure > 0.06) & (rel[:, 0] > -0.1) & (gap_c < 0.4) & ~keeper
    shoot = ~keeper & (dist_goal < 0.2 + 0.1 * skill) & ~restart
    pass_now = ~keeper & (pressure < 0.05 + 0.02 * skill) & jnp.any(open_mate)
    carrier_action = jnp.where(shoot, C.SHOT, jnp.where(pass_now, C.SHORT_PASS, dribble))
    carrier_action = jnp.where(keeper, C.LONG_PASS, carrier_action)
    taker = jnp.where(keeper, C.LONG_PASS, C.SHORT_PASS)
    carrier_action = jnp.where(restart, jnp.where(state.mode_timer >= 2, taker, C.IDLE), carrier_action)
    actions = jnp.where(has, carrier_action, actions)

    hesitate = noise[0] < 0.4 * (1.0 - skill)
    return jnp.where(hesitate, C.IDLE, actions).astype(jnp.int32)


def run_and_shoot(
    pos: jax.Array, ball: jax.Array, has_ball: jax.Array, direction: jax.Array, sprint: jax.Array
) -> jax.Array:
    """``[N]`` actions of a simple script for ``N`` left players (a baseline, not the built-in AI):
    the player on the ball runs at the goal and shoots within 0.3 of it, the others run at the
    ball; each turns first, then sprints.

    Args:
        pos: ``[N, 2]`` the players' positions.
        ball: ``[2]`` the ball's position.
        has_ball: ``[N]`` bool, the player has the ball.
        direction: ``[N]`` int, each player's sticky move direction (0 none, 1..8).
        sprint: ``[N]`` bool, each player's sticky sprint.

    It reads only what both ``football-v0`` and the real GRF show (positions, the ball, its owner
    and the player's own sticky actions), so the same script plays in either world.
    """
    goal = jnp.asarray([1.0, 0.0])
    target = jnp.where(has_ball[:, None], goal[None], jnp.asarray(ball)[None, :2])
    best = 1 + argmax(planar_dot(target - pos, jnp.asarray(C.DIRECTIONS[1:])), axis=-1)
    move = jnp.where((best == direction) & ~sprint, C.SPRINT, best)
    shoot = has_ball & (planar_norm(goal - pos) < 0.3)
    return jnp.where(shoot, C.SHOT, move).astype(jnp.int32)
