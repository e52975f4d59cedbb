"""The scenarios (players, positions, limits) and the generator of start states.

Positions follow GRF's scenario files: the left team's in global coordinates, the right team's in
its own frame (its keeper at ``x = -1``), which :func:`build_teams` turns around (``x, y -> -x,
-y``). Academy scenarios end on a goal, on the ball leaving play and on the defence winning the
ball, as GRF's academy files configure (``end_episode_on_score``, ``..._out_of_play``,
``..._possession_change``); full games play on through restarts to their limit.

Every scenario GRF ships (the academy files, ``5_vs_5`` and the 11 vs 11 games) has the players,
roles, ball spot, limit and difficulties of its file; ``academy_5_vs_2_with_keeper``
and ``academy_2_vs_3_with_keeper`` are not GRF's: five attackers (the carrier at the top of the box,
two wide, two behind) against two centre backs and a keeper, and two attackers against three
centre backs and a keeper, all starting 0.12-0.38 from goal as GRF's ``3_vs_1`` does.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

from marlax.envs.football import constants as C
from marlax.envs.football.types import FootballState, Teams
from marlax.errors import MarlaxError, suggest

Player = tuple[float, float, int]  # (x, y, role)


@dataclasses.dataclass(frozen=True)
class Scenario:
    """One scenario.

    Attributes:
        name: GRF's scenario name.
        ball: the ball's start ``(x, y)``.
        left: the left team's players, global coordinates, in the file's order.
        right: the right team's players, in the right team's own frame.
        limit: steps of an episode (GRF's ``game_duration``).
        academy: the episode ends on a goal, out of play or possession change.
        difficulty: GRF's ``right_team_difficulty`` for this scenario.
        left_difficulty: GRF's ``left_team_difficulty`` (the built-in AI's skill for the left
            players no agent controls).
    """

    name: str
    ball: tuple[float, float]
    left: tuple[Player, ...]
    right: tuple[Player, ...]
    limit: int = 400
    academy: bool = True
    difficulty: float = 0.6
    left_difficulty: float = 1.0


_KEEPER: tuple[Player, ...] = ((-1.0, 0.0, C.GK),)
_BACK_FOUR: tuple[Player, ...] = (
    (-0.672, -0.19576, C.LB),
    (-0.75, -0.06356, C.CB),
    (-0.75, 0.063559, C.CB),
    (-0.672, 0.19576, C.RB),
)
_FORMATION_11: tuple[Player, ...] = (
    (-1.0, 0.0, C.GK),
    (0.0, 0.02, C.RM),
    (0.0, -0.02, C.CF),
    (-0.422, -0.19576, C.LB),
    (-0.5, -0.06356, C.CB),
    (-0.5, 0.063559, C.CB),
    (-0.422, 0.19576, C.RB),
    (-0.184212, -0.10568, C.CM),
    (-0.267574, 0.0, C.CM),
    (-0.184212, 0.10568, C.CM),
    (-0.01, -0.2161, C.LM),
)
# The second team of GRF's 11 vs 11 files: its forwards stand back from the ball.
_FORMATION_11_AWAY: tuple[Player, ...] = (
    _FORMATION_11[0],
    (-0.05, 0.0, C.RM),
    (-0.01, 0.216102, C.CF),
    *_FORMATION_11[3:10],
    (-0.01, -0.2161, C.LM),
)
_COUNTER_LEFT: tuple[Player, ...] = (
    *_KEEPER,
    *_BACK_FOUR,
    (-0.434, -0.10568, C.CM),
    (-0.434, 0.10568, C.CM),
    (0.5, -0.3161, C.CM),
    (0.25, -0.1, C.LM),
    (0.25, 0.1, C.RM),
    (0.35, 0.316102, C.CF),
)


def _counter_right(second_back: float) -> tuple[Player, ...]:
    """The right team of GRF's counterattack files (own frame): one centre back caught upfield in
    the easy one (``second_back = 0.4``), both back (``-0.4``) in the hard one."""
    return (
        (-1.0, 0.0, C.GK),
        (0.128, -0.19576, C.LB),
        (second_back, -0.06356, C.CB),
        (-0.4, 0.063559, C.CB),
        (0.128, -0.19576, C.RB),
        (0.365, -0.10568, C.CM),
        (0.282, 0.0, C.CM),
        (0.365, 0.10568, C.CM),
        (0.54, -0.3161, C.LM),
        (0.51, 0.0, C.RM),
        (0.54, 0.316102, C.CF),
    )


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario(
            "academy_empty_goal_close",
            ball=(0.77, 0.0),
            left=(*_KEEPER, (0.75, 0.0, C.CB)),
            right=((1.0, 0.0, C.GK),),  # the keeper stands at the far goal: the goal is empty
        ),
        Scenario(
            "academy_run_to_score_with_keeper",
            ball=(0.02, 0.0),
            left=(*_KEEPER, (0.0, 0.0, C.CB)),
            right=(
                (-1.0, 0.0, C.GK),
                (0.12, 0.2, C.LB),
                (0.12, 0.1, C.CB),
                (0.12, 0.0, C.CM),
                (0.12, -0.1, C.CB),
                (0.12, -0.2, C.RB),
            ),
        ),
        Scenario(
            "academy_pass_and_shoot_with_keeper",
            ball=(0.7, -0.28),
            left=(*_KEEPER, (0.7, 0.0, C.CB), (0.7, -0.3, C.CB)),
            right=((-1.0, 0.0, C.GK), (-0.75, 0.3, C.CB)),
        ),
        Scenario(
            "academy_run_pass_and_shoot_with_keeper",
            ball=(0.7, -0.28),
            left=(*_KEEPER, (0.7, 0.0, C.CB), (0.7, -0.3, C.CB)),
            right=((-1.0, 0.0, C.GK), (-0.75, 0.1, C.CB)),
        ),
        Scenario(
            "academy_3_vs_1_with_keeper",
            ball=(0.62, 0.0),
            left=(*_KEEPER, (0.6, 0.0, C.CM), (0.7, 0.2, C.CM), (0.7, -0.2, C.CM)),
            right=((-1.0, 0.0, C.GK), (-0.75, 0.0, C.CB)),
        ),
        Scenario(
            "academy_counterattack_easy",
            ball=(0.26, -0.11),
            left=_COUNTER_LEFT,
            right=_counter_right(0.4),
        ),
        Scenario(
            "academy_counterattack_hard",
            ball=(0.26, -0.11),
            left=_COUNTER_LEFT,
            right=_counter_right(-0.4),
        ),
        Scenario(
            "academy_5_vs_2_with_keeper",
            ball=(0.62, 0.0),
            left=(
                *_KEEPER,
                (0.6, 0.0, C.CF),
                (0.55, -0.25, C.LM),
                (0.55, 0.25, C.RM),
                (0.45, -0.1, C.AM),
                (0.45, 0.1, C.CM),
            ),
            right=((-1.0, 0.0, C.GK), (-0.78, 0.06, C.CB), (-0.78, -0.06, C.CB)),
        ),
        Scenario(
            "academy_2_vs_3_with_keeper",
            ball=(0.62, -0.05),
            left=(*_KEEPER, (0.6, -0.05, C.CF), (0.6, 0.15, C.CF)),
            right=((-1.0, 0.0, C.GK), (-0.75, 0.12, C.CB), (-0.75, 0.0, C.CB), (-0.75, -0.12, C.CB)),
        ),
        Scenario(
            "5_vs_5",
            ball=(0.0, 0.0),
            left=(*_KEEPER, (0.0, 0.02, C.RM), (0.0, -0.02, C.CF), (-0.1, -0.1, C.LB), (-0.1, 0.1, C.CB)),
            right=(
                *_KEEPER,
                (-0.04, 0.04, C.RM),
                (-0.04, -0.04, C.CF),
                (-0.1, -0.1, C.LB),
                (-0.1, 0.1, C.CB),
            ),
            limit=3000,
            academy=False,
            difficulty=0.05,
            left_difficulty=0.05,
        ),
        Scenario(
            "11_vs_11_easy_stochastic",
            ball=(0.0, 0.0),
            left=_FORMATION_11,
            right=_FORMATION_11_AWAY,
            limit=3000,
            academy=False,
            difficulty=0.05,
        ),
        Scenario(
            "11_vs_11_hard_stochastic",
            ball=(0.0, 0.0),
            left=_FORMATION_11,
            right=_FORMATION_11_AWAY,
            limit=3000,
            academy=False,
            difficulty=0.95,
        ),
    )
}


def get(name: str) -> Scenario:
    """The scenario called ``name`` (a one-line :class:`MarlaxError` naming close matches otherwise)."""
    if name not in SCENARIOS:
        raise MarlaxError(
            f"football: unknown scenario {name!r}{suggest(name, SCENARIOS)}; allowed: {', '.join(SCENARIOS)}"
        )
    return SCENARIOS[name]


def build_teams(scenario: Scenario, controlled: int, difficulty: float, left_difficulty: float) -> Teams:
    """Static team facts of ``scenario`` with its first ``controlled`` left players as the agents.

    ``controlled = 0`` means every left outfield player (at least one agent). Agents take the left
    outfield players in the file's order, then the keeper (GRF's order of controlled players).
    """
    num_left, num_right = len(scenario.left), len(scenario.right)
    if max(num_left, num_right) > C.MAX_PLAYERS:
        raise MarlaxError(f"football: at most {C.MAX_PLAYERS} players a team")
    left_roles = np.asarray([p[2] for p in scenario.left], np.int32)
    order = [i for i in range(num_left) if left_roles[i] != C.GK] + [
        i for i in range(num_left) if left_roles[i] == C.GK
    ]
    outfield = int((left_roles != C.GK).sum())
    k = int(controlled) if controlled else max(outfield, 1)
    if not 1 <= k <= num_left:
        raise MarlaxError(
            f"football: controlled must be in 1..{num_left} for {scenario.name} (its left team has "
            f"{num_left} players; 0 means the {outfield} outfield players), got {controlled}"
        )
    right = np.asarray([(-x, -y) for x, y, _ in scenario.right], np.float32).reshape(-1, 2)
    left = np.asarray([(x, y) for x, y, _ in scenario.left], np.float32)
    home = (np.concatenate([left, right]) * np.asarray(C.PLAYER_SCALE, np.float32)).astype(np.float32)
    team = np.asarray([0] * num_left + [1] * num_right, np.int32)
    role = np.concatenate([left_roles, np.asarray([p[2] for p in scenario.right], np.int32)])
    skill = np.where(team == 0, left_difficulty, difficulty).astype(np.float32)
    return Teams(num_left, num_right, team, role, home, np.asarray(order[:k], np.int32), skill)


def start_state(scenario: Scenario, teams: Teams) -> FootballState:
    """The scenario's start, as GRF's first observation shows it: players at their (scaled)
    positions, still; the ball loose on its spot, in normal play (full games too). An attacker
    at the ball takes it in the first step."""
    p = teams.num_players
    home = jnp.asarray(teams.home)
    ball = jnp.asarray([*scenario.ball, 0.0], jnp.float32)
    return FootballState(
        step=jnp.zeros((), jnp.int32),
        pos=home,
        vel=jnp.zeros((p, 2), jnp.float32),
        direction=jnp.zeros((p,), jnp.int32),
        sprint=jnp.zeros((p,), jnp.bool_),
        dribble=jnp.zeros((p,), jnp.bool_),
        stun=jnp.zeros((p,), jnp.int32),
        cooldown=jnp.zeros((p,), jnp.int32),
        ball_pos=ball,
        ball_vel=jnp.zeros((3,), jnp.float32),
        owner=jnp.asarray(-1, jnp.int32),
        last_touch=jnp.asarray(-1, jnp.int32),
        game_mode=jnp.asarray(C.NORMAL, jnp.int32),
        mode_timer=jnp.zeros((), jnp.int32),
        score=jnp.zeros((2,), jnp.int32),
        checkpoints=jnp.zeros((len(teams.controlled),), jnp.int32),
        passer=jnp.asarray(-1, jnp.int32),
        pass_x=jnp.zeros((), jnp.float32),
    )
