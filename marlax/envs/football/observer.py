"""What the agents see: GRF's ``simple115v2`` vector, the global state and the entity view.

``simple115v2`` (``[N, 115]`` float32), in GRF's order, every coordinate global (the agents are
the left team, so GRF's mirroring for right-team agents never applies):

* ``[0:22]`` left team positions, ``(x, y)`` per player slot 0..10 in the scenario's order;
* ``[22:44]`` left team directions (velocity per step);
* ``[44:66]`` right team positions; ``[66:88]`` right team directions;
* ``[88:91]`` ball ``(x, y, z)``, ``z`` the height of its centre in metres as GRF reports it
  (``C.BALL_REST_Z`` on the grass); ``[91:94]`` ball direction, its ``z`` in metres per step;
* ``[94:97]`` ball ownership one-hot: none, left, right;
* ``[97:108]`` active player one-hot over the left team's 11 slots: agent ``i``'s own player;
* ``[108:115]`` game mode one-hot (GRF's 7 modes).

Slots of players a scenario lacks hold -1 for both position and direction values, as GRF's
``simple115v2`` pads them.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from marlax.envs.core import Entities
from marlax.envs.football import constants as C
from marlax.envs.football.types import FootballState, Teams

OBS_SIZE = 115
ENTITY_FEATURES = 3 + C.NUM_ROLES + 4
"""Entity features: team one-hot (left, right, ball), role one-hot (10), has the ball, height,
controlled by an agent, sprinting."""


def _slots(values: jax.Array, count: int) -> jax.Array:
    """``[22]``: ``values [count, 2]`` flattened and padded with -1 to 11 players."""
    pad = jnp.full((C.MAX_PLAYERS - count, 2), -1.0, jnp.float32)
    return jnp.concatenate([values.astype(jnp.float32), pad]).reshape(-1)


def ball_metres(value: jax.Array, rest: float) -> jax.Array:
    """``[3]``: a ball position or velocity with its height turned from pitch units into GRF's
    metres (above ``rest``, the centre's height on the grass)."""
    return jnp.concatenate([value[:2], rest + C.HEIGHT_METRES * value[2:3]]).astype(jnp.float32)


def shared_part(state: FootballState, teams: Teams) -> tuple[jax.Array, jax.Array]:
    """``([97], [7])``: everything before the active player slot, and the game mode one-hot."""
    nl = teams.num_left
    owner_team = jnp.where(state.owner >= 0, jnp.asarray(teams.team)[jnp.maximum(state.owner, 0)], -1)
    head = jnp.concatenate(
        [
            _slots(state.pos[:nl], nl),
            _slots(state.vel[:nl], nl),
            _slots(state.pos[nl:], teams.num_right),
            _slots(state.vel[nl:], teams.num_right),
            ball_metres(state.ball_pos, C.BALL_REST_Z),
            ball_metres(state.ball_vel, 0.0),
            jax.nn.one_hot(owner_team + 1, 3, dtype=jnp.float32),
        ]
    )
    return head, jax.nn.one_hot(state.game_mode, C.NUM_MODES, dtype=jnp.float32)


def simple115v2(state: FootballState, teams: Teams) -> jax.Array:
    """``[N, 115]``: each agent's ``simple115v2`` with its own player as the active one."""
    head, mode = shared_part(state, teams)
    n = len(teams.controlled)
    active = jax.nn.one_hot(jnp.asarray(teams.controlled), C.MAX_PLAYERS, dtype=jnp.float32)  # [N, 11]
    return jnp.concatenate(
        [jnp.broadcast_to(head, (n, head.shape[0])), active, jnp.broadcast_to(mode, (n, C.NUM_MODES))], -1
    )


def global_state(state: FootballState, teams: Teams) -> jax.Array:
    """``[115]``: ``simple115v2`` with no active player (its 11 slots zero)."""
    head, mode = shared_part(state, teams)
    return jnp.concatenate([head, jnp.zeros((C.MAX_PLAYERS,), jnp.float32), mode])


def entity_order(teams: Teams) -> np.ndarray:
    """``[P]`` player indices in entity order: the agents' players first, then the others."""
    rest = [i for i in range(teams.num_players) if i not in set(teams.controlled.tolist())]
    return np.asarray([*teams.controlled.tolist(), *rest], np.int32)


def entities(state: FootballState, teams: Teams) -> Entities:
    """``P + 1`` entities: the agents' players (agent order), the other players (left, then
    right), then the ball. ``pos``/``vel`` ``(x, y)`` in pitch coordinates; ``kind`` 0 left player,
    1 right player, 2 ball; ``feat [E, 17]``: team one-hot (3), role one-hot (10, zeros for the
    ball), has the ball (the ball: owned by anyone), height (the ball's ``z``, 0 for players),
    controlled by an agent, sprinting."""
    order = entity_order(teams)
    p = teams.num_players
    team = teams.team[order]
    kind = np.concatenate([team, [2]]).astype(np.int32)
    pos = jnp.concatenate([state.pos[order], state.ball_pos[None, :2]])
    vel = jnp.concatenate([state.vel[order], state.ball_vel[None, :2]])
    team_hot = np.eye(3, dtype=np.float32)[kind]
    role_hot = np.concatenate(
        [np.eye(C.NUM_ROLES, dtype=np.float32)[teams.role[order]], np.zeros((1, C.NUM_ROLES))]
    )
    has = jnp.concatenate([jnp.asarray(order) == state.owner, (state.owner >= 0)[None]])
    height = jnp.concatenate([jnp.zeros((p,)), state.ball_pos[2:3]])
    controlled = np.zeros((p + 1,), np.float32)
    controlled[: len(teams.controlled)] = 1.0
    sprint = jnp.concatenate([state.sprint[order], jnp.zeros((1,), jnp.bool_)])
    feat = jnp.concatenate(
        [
            jnp.asarray(team_hot),
            jnp.asarray(role_hot, jnp.float32),
            has[:, None].astype(jnp.float32),
            height[:, None].astype(jnp.float32),
            jnp.asarray(controlled)[:, None],
            sprint[:, None].astype(jnp.float32),
        ],
        -1,
    )
    return Entities.build(pos, kind, vel=vel, feat=feat)
