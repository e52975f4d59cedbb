"""State and static layout of the football world.

``P = L + R`` players share one player axis, the left team's ``L`` first (in the scenario file's
order, so the left keeper is player 0 in every built-in scenario), then the right team's ``R``.
Positions are global pitch coordinates (the left team attacks ``x = +1``).
"""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
from flax import struct

from marlax.envs.core import EnvState


@struct.dataclass
class FootballState(EnvState):
    """Everything a football episode holds (P players, N agents).

    Attributes:
        step: ``[]`` int32 steps taken in the episode.
        pos: ``[P, 2]`` float32 player positions ``(x, y)``.
        vel: ``[P, 2]`` float32 player velocities per step (GRF's "directions").
        direction: ``[P]`` int32 sticky move direction, 0 none or an action id 1..8.
        sprint: ``[P]`` bool sticky sprint flag.
        dribble: ``[P]`` bool sticky dribble flag.
        stun: ``[P]`` int32 steps a slider still lies on the ground (cannot move or take the ball).
        cooldown: ``[P]`` int32 steps before a recent kicker may control the ball again.
        ball_pos: ``[3]`` float32 ball ``(x, y, z)``, ``z`` the height in pitch units.
        ball_vel: ``[3]`` float32 ball velocity per step.
        owner: ``[]`` int32 the player who has the ball, -1 for none.
        last_touch: ``[]`` int32 team that touched the ball last (0 left, 1 right, -1 nobody yet).
        game_mode: ``[]`` int32 GRF's game mode (0 normal .. 6 penalty).
        mode_timer: ``[]`` int32 steps since the current restart began (0 in normal play).
        score: ``[2]`` int32 goals of the left and the right team.
        checkpoints: ``[N]`` int32 checkpoint rewards each agent has collected this episode.
        passer: ``[]`` int32 the player whose pass (long, high or short) is still travelling, -1 for
            none (set by the kick, cleared when anyone takes the ball or it goes dead).
        pass_x: ``[]`` float32 the ball's ``x`` when that pass was kicked.
    """

    pos: jax.Array
    vel: jax.Array
    direction: jax.Array
    sprint: jax.Array
    dribble: jax.Array
    stun: jax.Array
    cooldown: jax.Array
    ball_pos: jax.Array
    ball_vel: jax.Array
    owner: jax.Array
    last_touch: jax.Array
    game_mode: jax.Array
    mode_timer: jax.Array
    score: jax.Array
    checkpoints: jax.Array
    passer: jax.Array
    pass_x: jax.Array


@dataclasses.dataclass(frozen=True, eq=False)
class Teams:
    """Static facts of a built scenario (numpy, known at trace time).

    Attributes:
        num_left: L, the left team's players.
        num_right: R, the right team's players.
        team: ``[P]`` int32, 0 left, 1 right.
        role: ``[P]`` int32 GRF role ids (``constants.GK`` ..).
        home: ``[P, 2]`` float32 start positions, global coordinates (also the kick-off formation).
        controlled: ``[N]`` int32 the player each agent controls (left outfield players first).
        difficulty: ``[P]`` float32 the built-in AI's skill per player (its team's difficulty).
    """

    num_left: int
    num_right: int
    team: np.ndarray
    role: np.ndarray
    home: np.ndarray
    controlled: np.ndarray
    difficulty: np.ndarray

    @property
    def num_players(self) -> int:
        return self.num_left + self.num_right

    @property
    def keeper(self) -> np.ndarray:
        """``[P]`` bool: goalkeepers."""
        return self.role == 0

    @property
    def sign(self) -> np.ndarray:
        """``[P]`` float32: +1 for the left team (attacks +x), -1 for the right."""
        return np.where(self.team == 0, 1.0, -1.0).astype(np.float32)
