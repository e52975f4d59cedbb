"""Numbers of the football world: GRF's pitch, actions, game modes and roles, and the physics.

Units: positions are GRF's pitch units (``x`` in ``[-1, 1]``, ``y`` in ``[-0.42, 0.42]``; one unit is
52.5 m of a 105 m x 68 m pitch); the ball's height ``z`` uses the same unit. One step is 0.1 s of
game time; velocities ("directions", as GRF calls them) are displacements per step.
"""

from __future__ import annotations

import numpy as np

PITCH_X = 1.0
PITCH_Y = 0.42
GOAL_Y = 0.044  # GRF's posts at y = +-0.044
CROSSBAR = 2.44 / 52.5  # crossbar height (2.44 m) in pitch units
BOX_X = 1.0 - 16.5 / 52.5  # the penalty box's depth (16.5 m) ...
BOX_Y = 20.16 / 52.5  # ... and half width (40.3 m / 2)
PLAYER_BOUND_X = 1.05  # players may step this far past the lines
PLAYER_BOUND_Y = 0.46
MAX_PLAYERS = 11  # slots per team in simple115v2

# GRF's default action set, same ids.
IDLE, LEFT, TOP_LEFT, TOP, TOP_RIGHT, RIGHT, BOTTOM_RIGHT, BOTTOM, BOTTOM_LEFT = range(9)
LONG_PASS, HIGH_PASS, SHORT_PASS, SHOT = 9, 10, 11, 12
SPRINT, RELEASE_DIRECTION, RELEASE_SPRINT, SLIDING, DRIBBLE, RELEASE_DRIBBLE = 13, 14, 15, 16, 17, 18
NUM_ACTIONS = 19
ACTION_NAMES = (
    "idle",
    "left",
    "top_left",
    "top",
    "top_right",
    "right",
    "bottom_right",
    "bottom",
    "bottom_left",
    "long_pass",
    "high_pass",
    "short_pass",
    "shot",
    "sprint",
    "release_direction",
    "release_sprint",
    "sliding",
    "dribble",
    "release_dribble",
)
# Unit vector of each sticky direction 0..8 (0: none). GRF's "top" is -y (the top of its mini-map).
_D = 1.0 / np.sqrt(2.0)
DIRECTIONS = np.asarray(
    [[0, 0], [-1, 0], [-_D, -_D], [0, -1], [_D, -_D], [1, 0], [_D, _D], [0, 1], [-_D, _D]], np.float32
)
# The same direction seen from the other end of the pitch (x -> -x, y -> -y): how a script written
# for a team attacking +x is turned into the right team's actions.
MIRRORED_DIRECTION = np.asarray([0, 5, 6, 7, 8, 1, 2, 3, 4], np.int32)

# GRF's game modes.
NORMAL, KICK_OFF, GOAL_KICK, FREE_KICK, CORNER, THROW_IN, PENALTY = range(7)
NUM_MODES = 7

# GRF's player roles.
GK, CB, LB, RB, DM, CM, LM, RM, AM, CF = range(10)
NUM_ROLES = 10
ROLE_NAMES = ("GK", "CB", "LB", "RB", "DM", "CM", "LM", "RM", "AM", "CF")

# Why an episode ended (``info["end_cause"]``).
RUNNING, SCORED, CONCEDED, OUT_OF_PLAY, POSSESSION_LOST, TIME_LIMIT = range(6)
END_CAUSES = ("running", "scored", "conceded", "out_of_play", "possession_lost", "time_limit")

# Players: top speeds per step (0.0105 = 5.5 m/s jogging, 0.0155 = 8.1 m/s sprinting), acceleration.
RUN_SPEED = 0.0105
SPRINT_SPEED = 0.0155
BALL_RUN_SPEED = 0.0095  # carrying the ball
BALL_SPRINT_SPEED = 0.013
DRIBBLE_SPEED = 0.0065  # with the dribble flag on: slower, closer control
ACCELERATION = 0.003  # largest change of velocity per step
SLIDE_SPEED = 0.02  # the lunge of a sliding tackle
SLIDE_STUN = 8  # steps a slider lies on the ground
KICK_COOLDOWN = 4  # steps after a kick before the kicker may control the ball again

# Ball: gravity, drag in the air, rolling friction on the ground, bounce.
HEIGHT_METRES = 52.5  # metres per unit of the ball's height (the pitch's half length, as for x)
GRAVITY = 9.81 * 0.1**2 / HEIGHT_METRES  # per step squared
AIR_DRAG = 0.995
ROLL_DAMPING = 0.96  # horizontal speed kept per step while rolling
BOUNCE = 0.45  # share of vertical speed kept in a bounce
BALL_OFFSET = 0.008  # the carried ball lies this far ahead of its carrier
DRIBBLE_OFFSET = 0.004

# Control and contests.
CONTROL_DIST = 0.015  # a free ball this close to a player (at most CONTROL_HEIGHT up) can be taken
CONTROL_HEIGHT = 0.035
KEEPER_REACH = 0.03  # a keeper in its box reaches farther and higher
KEEPER_HEIGHT = 0.05
EASY_BALL_SPEED = 0.02  # slower balls are always controlled; faster ones less often
TACKLE_DIST = 0.015
TACKLE_PROB = 0.25  # per step and challenger; halved against a dribbling carrier
SLIDE_DIST = 0.035
SLIDE_PROB = 0.75

# Kicks: horizontal speeds per step and the lofts.
SHORT_PASS_SPEED = (0.015, 0.05)  # rolling: speed for the distance, clipped to this range
SHOT_SPEED = 0.06
SHOT_LOFT = (0.002, 0.008)  # a shot's vertical speed: a low drive
SHOT_ERROR = (0.02, 0.12, 0.05)  # angle std (radians): base + per unit of distance + under pressure
PRESSURE_DIST = 0.05  # an opponent this close puts the kicker under pressure

# Restarts.
RESTART_TIMEOUT = 10  # steps a taker may wait before the restart is played for it (a short pass)
RESTART_CLEARANCE = 0.1  # opponents keep this far from a restart spot

# GRF's checkpoint reward.
NUM_CHECKPOINTS = 10
CHECKPOINT_REWARD = 0.1
LANDING_GRIP = 0.7  # share of horizontal speed a steeply falling ball keeps when it lands
STEEP_FALL = 0.01  # vertical speed (per step) from which a landing takes the full grip
LONG_PASS_SPEED = 0.035  # horizontal speed of a long (lofted) pass
HIGH_PASS_SPEED = 0.025  # ... and of a high pass, which flies longer and higher
LOFT_AIM = 0.85  # lofted passes land this share of the way to the receiver, then roll on

# What gfootball 2.10.2's engine does with a scenario file, measured on its first observations:
# it places each player at the file's position scaled by these (its formation's pitch is a
# little larger than the observation's), the ball at the file's spot unscaled and loose, and it
# reports the ball's height as its centre's, in metres (``BALL_REST_Z`` when it lies on the grass).
PLAYER_SCALE = (1.011029, 1.01627)
BALL_REST_Z = 0.110616
