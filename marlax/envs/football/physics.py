"""One step of football physics: sticky flags, kicks, running, the ball's flight and who has it.

:func:`advance` applies every player's action (``[P]`` GRF action ids, global frame) to a state
and reports what happened to the ball (goals, the lines it crossed); restarts and episode ends
are the environment's (``env.py``). In order:

1. Sticky flags: a direction action (1-8) sets the player's direction until ``release_direction``;
   ``sprint``/``release_sprint`` and ``dribble``/``release_dribble`` set their flags (GRF's sticky
   actions; ``idle`` keeps them all). A stunned slider's actions are ignored.
2. Kicks: the player with the ball kicking (long/high/short pass, shot) releases it with a new
   velocity (:func:`kick_velocity`) and may not control it for ``KICK_COOLDOWN`` steps. During a
   restart the taker cannot move; one who waits ``RESTART_TIMEOUT`` steps plays a short pass.
3. Running: each player's velocity turns toward its direction at its speed (jogging, sprinting,
   carrying the ball or dribbling: ``constants``) by at most ``ACCELERATION`` per step; a sliding
   player lunges at ``SLIDE_SPEED`` and lies ``SLIDE_STUN`` steps. Players stay within
   ``PLAYER_BOUND_X/Y``; they pass through each other (no body contact).
4. The ball: a carried ball sits ``BALL_OFFSET`` ahead of its carrier (closer when dribbling); a
   free ball flies under gravity with air drag, bounces (``BOUNCE``), loses speed on landing (the
   more, the steeper it falls) and rolls with friction (``ROLL_DAMPING``). It never bounces off a
   line: crossing one puts it out.
5. Possession, in normal play: a challenger within ``TACKLE_DIST`` of the carried ball wins it with
   ``TACKLE_PROB`` per step (half against a dribbler), a slider within ``SLIDE_DIST`` with
   ``SLIDE_PROB``; a free ball is controlled by a player within ``CONTROL_DIST`` of its path this
   step (keepers in their box: ``KEEPER_REACH``, higher balls), surely when slow, less often the
   faster it is. The nearest successful player gets it.
6. Goal and lines: the ball crossing a goal line between the posts under the bar is a goal;
   elsewhere across a goal line or a side line it is out of play.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from marlax.envs.football import constants as C
from marlax.envs.football.ops import argmax, argmin, planar_dot, planar_inner, planar_norm, planar_norm2
from marlax.envs.football.types import FootballState, Teams

BIG = 1e9


def _unit(v: jax.Array) -> tuple[jax.Array, jax.Array]:
    """``(v / |v|, |v|)`` over the last axis; zero vectors stay zero."""
    norm = planar_norm(v)
    return v / jnp.maximum(norm, 1e-9)[..., None], norm


def segment_distance2(p: jax.Array, a: jax.Array, b: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Squared distance of points ``p [..., 2]`` to the segment ``a -> b`` and the segment parameter ``t``."""
    ab = b - a
    t = jnp.clip(planar_inner(p - a, ab) / jnp.maximum(planar_norm2(ab), 1e-12), 0.0, 1.0)
    return planar_norm2(p - (a + t[..., None] * ab)), t


def segment_distance(p: jax.Array, a: jax.Array, b: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Distance of points ``p [..., 2]`` to the segment ``a -> b`` and the segment parameter ``t``."""
    d2, t = segment_distance2(p, a, b)
    return jnp.sqrt(d2), t


def facing(state: FootballState, teams: Teams, direction: jax.Array) -> jax.Array:
    """``[P, 2]`` unit vectors each player faces: its sticky direction, else its run, else the goal."""
    dirs = jnp.asarray(C.DIRECTIONS)[direction]
    run, speed = _unit(state.vel)
    attack = jnp.stack([jnp.asarray(teams.sign), jnp.zeros(teams.num_players)], -1)
    return jnp.where((direction > 0)[:, None], dirs, jnp.where((speed > 1e-5)[:, None], run, attack))


def kick_velocity(
    noise: jax.Array, state: FootballState, teams: Teams, kicker: jax.Array, kind: jax.Array, aim: jax.Array
) -> jax.Array:
    """``[3]`` ball velocity of a kick of ``kind`` (long/high/short pass, shot) by ``kicker``.

    A pass goes to the teammate best placed in the kicker's direction ``aim [2]`` (the receiver
    whose bearing agrees most with it, near the kind's preferred length, on a lane no opponent
    blocks), led by the receiver's velocity; with no teammate it goes ``aim`` at that length. A
    short pass rolls, fast enough to arrive; long and high passes are lofted to land short of the
    receiver. A shot aims inside the far post from the opponent keeper (at the centre of an empty
    goal), with an angular error of std ``base + k * distance (+ pressure)`` (``SHOT_ERROR``), and a
    little loft. ``noise [4]``: uniform numbers in ``[0, 1)`` for the shot's side, error (two,
    Box-Muller) and loft.
    """
    team = jnp.asarray(teams.team)
    idx = jnp.arange(teams.num_players)
    me = state.pos[kicker]
    mine = team[kicker]
    sign = jnp.where(mine == 0, 1.0, -1.0)
    mates = (team == mine) & (idx != kicker)
    opp = team != mine
    rel = state.pos - me
    rel_u, dist = _unit(rel)
    cos = planar_dot(rel_u, aim)
    pref = jnp.where(kind == C.SHORT_PASS, 0.2, jnp.where(kind == C.LONG_PASS, 0.45, 0.6))
    # [opp, mate]: how near each player stands to the lane to each teammate
    lane2, _ = segment_distance2(state.pos[:, None, :], me[None, None, :], state.pos[None, :, :])
    blocked = jnp.any(opp[:, None] & (lane2 < 0.03**2), axis=0)
    score = 2.0 * cos - 0.5 * jnp.abs(dist - pref) / pref - 1.0 * blocked
    best = argmax(jnp.where(mates, score, -BIG))
    lead = state.vel[best] * jnp.minimum(dist[best] / 0.03, 20.0) * 0.5
    target = jnp.where(jnp.any(mates), state.pos[best] + lead, me + aim * pref)
    u, d = _unit(target - me)
    d = jnp.maximum(d, 0.02)

    roll = jnp.clip(d * (1.0 - C.ROLL_DAMPING) * 2.0, *C.SHORT_PASS_SPEED)  # arrives at half pace
    loft_speed = jnp.where(kind == C.LONG_PASS, C.LONG_PASS_SPEED, C.HIGH_PASS_SPEED)
    flight = d * C.LOFT_AIM / loft_speed  # steps in the air
    pass_h = jnp.where(kind == C.SHORT_PASS, roll, loft_speed)
    pass_z = jnp.where(kind == C.SHORT_PASS, 0.0, C.GRAVITY * flight / 2.0)

    keeper = jnp.asarray(teams.keeper) & opp
    keeper_at = state.pos[argmax(keeper)]
    guarded = jnp.any(keeper) & (jnp.abs(keeper_at[0] - sign * C.PITCH_X) < 0.15)  # a keeper in goal
    keeper_y = keeper_at[1]
    side = jnp.where(keeper_y > 0.005, -1.0, jnp.where(keeper_y < -0.005, 1.0, jnp.sign(noise[0] - 0.5)))
    goal = jnp.stack([sign * C.PITCH_X, jnp.where(guarded, side * 0.75 * C.GOAL_Y, 0.0)])
    to_goal = goal - me
    pressure = jnp.min(jnp.where(opp, dist, BIG)) < C.PRESSURE_DIST
    base, per_unit, pressed = C.SHOT_ERROR
    std = base + per_unit * planar_norm(to_goal) + pressed * pressure
    normal = jnp.sqrt(-2.0 * jnp.log(jnp.maximum(noise[1], 1e-7))) * jnp.cos(2.0 * jnp.pi * noise[2])
    angle = jnp.arctan2(to_goal[1], to_goal[0]) + std * normal
    shot = jnp.stack([jnp.cos(angle), jnp.sin(angle)]) * C.SHOT_SPEED
    shot_z = C.SHOT_LOFT[0] + noise[3] * (C.SHOT_LOFT[1] - C.SHOT_LOFT[0])

    is_shot = kind == C.SHOT
    horizontal = jnp.where(is_shot, shot, u * pass_h)
    return jnp.concatenate([horizontal, jnp.where(is_shot, shot_z, pass_z)[None]]).astype(jnp.float32)


def fly(pos: jax.Array, vel: jax.Array) -> tuple[jax.Array, jax.Array]:
    """One step of a free ball ``(pos [3], vel [3])``: gravity, drag, bounces and rolling."""
    airborne = (pos[2] > 0.0) | (vel[2] > 0.0)
    vz = jnp.where(airborne, vel[2] - C.GRAVITY, 0.0)
    z = pos[2] + jnp.where(airborne, vz, 0.0)
    landed = airborne & (z <= 0.0)
    bounce = -vz * C.BOUNCE
    vz = jnp.where(landed, jnp.where(bounce < 2.0 * C.GRAVITY, 0.0, bounce), vz)
    z = jnp.maximum(z, 0.0)
    xy = pos[:2] + vel[:2]
    grip = 1.0 - (1.0 - C.LANDING_GRIP) * jnp.minimum(jnp.abs(bounce / C.BOUNCE) / C.STEEP_FALL, 1.0)
    factor = jnp.where(landed, grip, jnp.where(airborne, C.AIR_DRAG, C.ROLL_DAMPING))
    h = vel[:2] * factor
    h = jnp.where(planar_norm(h) < 1e-4, 0.0, h)
    return jnp.concatenate([xy, z[None]]), jnp.concatenate([h, vz[None]])


NOISE = 4  # uniform numbers a step needs besides one per player


def advance(noise: jax.Array, state: FootballState, actions: jax.Array, teams: Teams):
    """Apply ``actions [P]`` (global frame): ``(state, events)``, restarts not yet applied.

    ``noise [P + NOISE]``: uniform numbers in ``[0, 1)``, the step's only randomness (one draw per
    step keeps XLA:CPU from compiling a random-number kernel per use).

    ``events``: ``goal`` ``[]`` int32 (-1 none, else the scoring team), ``out`` ``[]`` int32 (0 in
    play, 1 over the right goal line, 2 over the left one, 3 over a side line; a goal is not out),
    ``kicked`` ``[]`` bool, ``kind`` ``[]`` int32 (the kick's action id or 0).
    """
    p = teams.num_players
    team = jnp.asarray(teams.team)
    sign = jnp.asarray(teams.sign)
    keeper = jnp.asarray(teams.keeper)
    idx = jnp.arange(p)
    actions = jnp.asarray(actions, jnp.int32)
    stunned = state.stun > 0
    a = jnp.where(stunned, C.IDLE, actions)
    restart = state.game_mode != C.NORMAL
    owner = state.owner
    o = jnp.maximum(owner, 0)
    is_owner = (idx == owner) & (owner >= 0)

    move = (a >= C.LEFT) & (a <= C.BOTTOM_LEFT)
    direction = jnp.where(move, a, jnp.where(a == C.RELEASE_DIRECTION, 0, state.direction))
    sprint = jnp.where(a == C.SPRINT, True, jnp.where(a == C.RELEASE_SPRINT, False, state.sprint))
    dribble = jnp.where(a == C.DRIBBLE, True, jnp.where(a == C.RELEASE_DRIBBLE, False, state.dribble))

    kinds = jnp.where((a >= C.LONG_PASS) & (a <= C.SHOT), a, 0)
    kind = jnp.where(owner >= 0, kinds[o], 0)
    forced = restart & (state.mode_timer >= C.RESTART_TIMEOUT) & (owner >= 0)
    kind = jnp.where(forced & (kind == 0), C.SHORT_PASS, kind)
    kicked = kind > 0
    face = facing(state, teams, direction)
    kick_vel = kick_velocity(noise[p:], state, teams, o, kind, face[o])

    carrier = is_owner & ~kicked
    run = jnp.where(sprint, C.SPRINT_SPEED, C.RUN_SPEED)
    with_ball = jnp.where(dribble, C.DRIBBLE_SPEED, jnp.where(sprint, C.BALL_SPRINT_SPEED, C.BALL_RUN_SPEED))
    target = jnp.asarray(C.DIRECTIONS)[direction] * jnp.where(carrier, with_ball, run)[:, None]
    change, size = _unit(target - state.vel)
    vel = state.vel + change * jnp.minimum(size, C.ACCELERATION)[:, None]
    vel = jnp.where(stunned[:, None], state.vel * 0.5, vel)
    slide = (a == C.SLIDING) & ~is_owner & ~restart
    vel = jnp.where(slide[:, None], face * C.SLIDE_SPEED, vel)
    frozen = restart & carrier
    vel = jnp.where(frozen[:, None], 0.0, vel)
    bound = jnp.asarray([C.PLAYER_BOUND_X, C.PLAYER_BOUND_Y])
    pos = jnp.clip(state.pos + vel, -bound, bound)
    stun = jnp.where(slide, C.SLIDE_STUN, jnp.maximum(state.stun - 1, 0))
    cooldown = jnp.where(is_owner & kicked, C.KICK_COOLDOWN, jnp.maximum(state.cooldown - 1, 0))

    prev = state.ball_pos
    holder = jnp.where(kicked, -1, owner)
    h = jnp.maximum(holder, 0)
    free_pos, free_vel = fly(prev, jnp.where(kicked, kick_vel, state.ball_vel))
    run_u, run_speed = _unit(vel[h])
    offset = jnp.where(dribble[h], C.DRIBBLE_OFFSET, C.BALL_OFFSET) * (run_speed > 1e-5)
    carried_pos = jnp.concatenate([pos[h] + run_u * offset, jnp.zeros((1,))])
    carried_vel = jnp.concatenate([vel[h], jnp.zeros((1,))])
    carrying = holder >= 0
    ball_pos = jnp.where(carrying, carried_pos, free_pos)
    ball_vel = jnp.where(carrying, carried_vel, free_vel)
    last_touch = jnp.where(kicked, team[o], state.last_touch)

    # Goal and lines, from the ball's move this step.
    a0, b0 = prev[:2], ball_pos[:2]
    over = jnp.abs(b0[0]) > C.PITCH_X
    line = jnp.sign(b0[0]) * C.PITCH_X
    t = jnp.clip((line - a0[0]) / jnp.where(jnp.abs(b0[0] - a0[0]) > 1e-9, b0[0] - a0[0], 1.0), 0.0, 1.0)
    y_cross = a0[1] + t * (b0[1] - a0[1])
    z_cross = prev[2] + t * (ball_pos[2] - prev[2])
    over_goal_line = over & (jnp.abs(y_cross) <= C.PITCH_Y)
    in_goal = over_goal_line & (jnp.abs(y_cross) < C.GOAL_Y) & (z_cross < C.CROSSBAR)
    goal = jnp.where(in_goal, jnp.where(b0[0] > 0, 0, 1), -1).astype(jnp.int32)
    side = (jnp.abs(b0[1]) > C.PITCH_Y) & ~over_goal_line
    out = jnp.where(in_goal, 0, jnp.where(over_goal_line, jnp.where(b0[0] > 0, 1, 2), jnp.where(side, 3, 0)))
    out = out.astype(jnp.int32)
    dead = (goal >= 0) | (out > 0)

    # Possession: challenges for a carried ball, control of a free one.
    live = ~restart & ~dead
    d_ball = planar_norm(pos - ball_pos[None, :2])
    upright = stun == 0
    rivals = team != team[h]
    tackle = carrying & rivals & upright & (d_ball < C.TACKLE_DIST)
    p_tackle = C.TACKLE_PROB * jnp.where(dribble[h], 0.5, 1.0)
    lunge = slide & (~carrying | rivals) & (d_ball < C.SLIDE_DIST)
    seg, t_seg = segment_distance(pos, prev[None, :2], ball_pos[None, :2])
    z_at = prev[2] + t_seg * (ball_pos[2] - prev[2])
    own_box = (sign * pos[:, 0] < -C.BOX_X) & (jnp.abs(pos[:, 1]) < C.BOX_Y)
    boxed = keeper & own_box
    reach = jnp.where(boxed, C.KEEPER_REACH, C.CONTROL_DIST)
    height = jnp.where(boxed, C.KEEPER_HEIGHT, C.CONTROL_HEIGHT)
    speed = planar_norm(jnp.where(kicked, kick_vel, state.ball_vel)[:2])
    p_control = jnp.where(
        boxed, jnp.clip(1.4 - speed / 0.06, 0.3, 1.0), jnp.clip(1.3 - speed / 0.05, 0.15, 1.0)
    )
    p_control = jnp.where(speed <= C.EASY_BALL_SPEED, 1.0, p_control)
    control = ~carrying & (seg < reach) & (z_at < height) & (cooldown == 0) & (upright | slide)
    u = noise[:p]
    wins = (tackle & (u < p_tackle)) | (lunge & (u < C.SLIDE_PROB)) | (control & (u < p_control))
    wins = wins & live
    winner = argmin(jnp.where(wins, jnp.where(control, seg, d_ball), BIG)).astype(jnp.int32)
    won = jnp.any(wins)
    new_owner = jnp.where(won, winner, jnp.where(dead, -1, holder)).astype(jnp.int32)
    ball_pos = jnp.where(won, jnp.concatenate([pos[winner], jnp.zeros((1,))]), ball_pos)
    ball_vel = jnp.where(won, jnp.concatenate([vel[winner], jnp.zeros((1,))]), ball_vel)
    last_touch = jnp.where(won, team[winner], last_touch).astype(jnp.int32)

    state = state.replace(
        pos=pos,
        vel=vel,
        direction=direction,
        sprint=sprint,
        dribble=dribble,
        stun=stun,
        cooldown=cooldown,
        ball_pos=ball_pos.astype(jnp.float32),
        ball_vel=ball_vel.astype(jnp.float32),
        owner=new_owner,
        last_touch=last_touch,
        game_mode=jnp.where(kicked, C.NORMAL, state.game_mode).astype(jnp.int32),
        mode_timer=jnp.where(kicked | ~restart, 0, state.mode_timer + 1).astype(jnp.int32),
    )
    return state, {"goal": goal, "out": out, "kicked": kicked, "kind": kind}
