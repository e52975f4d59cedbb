"""Robot warehouse (RWARE) and coloured robot warehouse (C-RWARE).

The rules, layouts, observations and rewards are those of the ``rware``
package (version 2.0.0, ``rware.warehouse.Warehouse`` with its registered
settings: ``msg_bits=0``, flattened observations, unnormalised coordinates),
written as batched array code over the agent axis ``[N]`` and the shelf axis
``[S]``. ``num_colours > 1`` turns the same world into the coloured warehouse
of the SePS paper (Christianos et al., 2021). Departures from the reference
are listed at the end of this docstring.

Layout. ``shelf_rows x shelf_columns`` blocks of shelves, each block two
cells wide and ``column_height`` cells tall. ``layout`` names the reference's
sizes (rows, columns): tiny (1, 3), small (2, 3), medium (2, 5), large (3, 5),
all with ``column_height = 8``; ``shelf_rows``/``shelf_columns`` > 0 override
the named size (columns must be odd). The grid is ``H x W`` with
``H = (column_height + 1) * shelf_rows + 2`` and ``W = 3 * shelf_columns + 1``;
cells are addressed ``(x, y)`` with ``y = 0`` the top row. Highways (corridors)
are the cells with ``x % 3 == 0``, ``y % (column_height + 1) == 0``, the bottom
row, and the two middle columns ``W // 2 - 1, W // 2`` in the last
``column_height + 2`` rows (the queue to the goals). Every other cell starts
with a shelf; shelves are numbered in row-major order of these cells. The two
goals (workstations) are ``(W // 2 - 1, H - 1)`` and ``(W // 2, H - 1)``.

Directions ``[N]`` int32: 0 UP (y - 1), 1 DOWN (y + 1), 2 LEFT (x - 1),
3 RIGHT (x + 1). Actions ``[N]`` int32 (before the colour mapping below):
0 NOOP, 1 FORWARD, 2 LEFT (turn anticlockwise), 3 RIGHT (turn clockwise),
4 TOGGLE_LOAD. Every action is always available (``action_mask`` all True).

One step, in order:

1. Targets. A FORWARD agent targets the cell ahead, clipped to the grid (so
   driving into the wall is standing still); every other agent targets its
   own cell. An agent carrying a shelf whose target holds a shelf is stopped
   (its action becomes NOOP) unless an agent on that cell carries that shelf:
   carried shelves may follow each other (if the one ahead moves on), but a
   carried shelf never passes under a standing one. Agents without a shelf
   drive under shelves freely.
2. Collisions, on the graph of intended moves (each agent an edge from its
   cell to its target). Following the target cells from any agent ends either
   at an empty cell or in a cycle. Cycles of more than two agents (rotations
   round a 2 x 2 square or a longer loop) all move; a two-cycle (two agents swapping cells head-on)
   does not move; a one-cycle is an agent standing still. Agents whose chain
   of targets runs into a cycle (a standing agent, a head-on pair, or a
   rotation) stay. Where agents' chains meet on their way to an empty cell,
   the queue that is longest behind a contested cell wins it, exactly as the
   reference keeps the longest path of each such tree: at each contested cell
   the contender with the most agents queued behind it (the longest chain
   ending at it) moves and every other contender and its whole queue stays.
   Tie rule: when contenders have equal queue lengths the reference's choice
   follows networkx's internal set order (it is not a property of the
   state); marlax lets the contender with the lowest agent index win.
   :func:`resolve_moves` returns the number of agents that moved through
   such a tie, so parity tests leave out exactly those transitions.
   The resolution is vectorised: queue lengths by ``N`` rounds (a
   ``lax.fori_loop``) of a gather over the four neighbours of each cell,
   "every contest on my way to an empty cell is won" and cycle membership by
   pointer doubling (``ceil(log2(N + 1))`` rounds).
3. Effects, each agent at once: moving agents move (their shelf with them);
   LEFT/RIGHT turn; TOGGLE_LOAD picks up the shelf under an empty-handed
   agent, or puts the carried shelf down when the agent is not on a highway
   (on a highway it does nothing).
4. Deliveries, goal by goal in order: a shelf at a goal (necessarily carried)
   that is in the request queue is delivered: its queue slot gets a new
   shelf drawn uniformly from the shelves not in the queue at that moment,
   and rewards are paid (below). The shelf stays on the agent. The second
   goal sees the queue as the first left it: if the first goal's new request
   is the shelf on the second goal, that one is delivered at once.
5. ``terminated`` is always False. ``truncated`` when ``step >= max_steps``
   (``max_steps = 0``: never) or when ``max_inactivity_steps > 0`` and that
   many steps in a row delivered nothing.

Rewards ``[N]`` float32, per delivery of a shelf of colour ``c`` by agent
``i`` (without colours every agent and shelf has colour 0):

* ``individual`` (the reference's default): +1 to ``i`` if ``colour_i == c``;
* ``global``: +1 to every agent of colour ``c``;
* ``two_stage``: +0.5 to ``i`` if ``colour_i == c``, and +0.5 more when that
  agent next puts a shelf down off the highways (any put-down clears the
  pending half).

Coloured warehouse (``num_colours = C``, 1-4; 1 is plain RWARE). Agents are
split evenly into colours in contiguous blocks (``colour_i = i * C // N``);
``agent_types`` are these colours. At reset every shelf gets a colour, a
uniformly random arrangement of ``S`` colours with ``S // C`` or
``S // C + 1`` shelves of each (``variant="seps2020"``: below). Requests ignore colour; a delivery of a shelf
of another colour still serves the request but pays its deliverer nothing,
so rewards are sparse and each colour has its own task. Each colour also has
its own observation and action spaces (the SePS "different observation and
action spaces"): with ``permute_obs`` agent ``i`` sees its observation vector
permuted by a fixed permutation of its colour (identity for colour 0, for
colour ``c > 0`` ``numpy.random.default_rng(c).permutation(D)``), and with
``rotate_actions`` its action ``a`` is executed as ``(a + colour_i) % 5``.

``variant="seps2020"``: the coloured warehouse as the SePS authors ran it
(the ``color`` branch of their ``robotic-warehouse`` repository, December
2020), each rule a departure from the paragraph above and from rware 2.0.0:

* colours change the action space only (the paper's Table 1 marks C-RWARE
  with the different-action-spaces symbol alone): no observation
  permutation (``permute_obs`` must stay unset or false);
* colour ``c`` executes action ``a`` as ``(a - c) % 5`` (with
  ``rotate_actions``, the default);
* a shelf at a goal carried by an agent of another colour is not delivered:
  the request stays in the queue, nobody is paid, and the step does not
  reset the inactivity counter;
* the observation of each window cell is has agent, the shelf's colour
  one-hot (``C`` values; zeros without a shelf, so it takes the place of has
  shelf) and shelf requested: ``F = C + 2``, without the other agents'
  directions; the agent's own 8 values are unchanged;
* every shelf's colour is drawn uniformly from the ``C`` colours,
  independently of the others (so a colour may have few shelves or none).

Agents' colours (contiguous blocks), the agent's own observation values,
rewards, ``global_state`` and ``entities`` are those of the default variant.

State (:class:`WarehouseState`):
    step ``[]`` int32; agent_pos ``[N, 2]`` int32 (x, y); agent_dir ``[N]``
    int32; carrying ``[N]`` int32 (shelf index, -1 for none);
    has_delivered ``[N]`` bool (two-stage reward pending); shelf_pos
    ``[S, 2]`` int32 (x, y; a carried shelf is at its agent's cell);
    shelf_colour ``[S]`` int32; requests ``[Q]`` int32 (distinct shelf
    indices, queue order kept); inactive_steps ``[]`` int32.

Observation ``[N, D]`` float32, the reference's flattened layout, with
``K = (2 * sensor_range + 1) ** 2`` and ``F = 7`` (``7 + C`` when ``C > 1``;
``C + 2`` in the ``seps2020`` variant, above), ``D = 8 + K * F`` (71 for the defaults):

* self: ``x, y`` (cells), carrying (0/1), direction one-hot (4), on highway;
* for each cell of the window centred on the agent, row-major (top row
  first, left to right), the agent's own cell included: has agent, that
  agent's direction one-hot (``1, 0, 0, 0`` when there is no agent, as in
  the reference), has shelf (standing or carried), shelf requested, and when
  ``C > 1`` the shelf's colour one-hot (zeros without a shelf). Cells outside
  the grid read as empty cells.

``global_state`` ``[H * W * L + 7 * N]`` float32, ``L = 2`` (``2 + C`` when
``C > 1``): per cell, row-major, has shelf, shelf requested (and the shelf's
colour one-hot); then per agent ``x, y``, direction one-hot, carrying.

``info``: ``deliveries`` ``[]`` int32, shelves delivered this step; ``ties``
``[]`` int32, agents that moved by winning a contested cell against an
equally long queue (the tie rule above decided it).

Reset (JAX random numbers; the distributions are the reference's): agents on
distinct cells drawn uniformly from all ``H * W`` cells, uniformly random
directions, every shelf on its home cell, ``Q`` distinct requested shelves
drawn uniformly (``request_queue_size = 0`` means ``Q = N``, the reference's
default difficulty; ``2N`` is its "easy", ``N // 2`` its "hard").

Departures from ``rware`` 2.0.0:

* at the time limit the reference returns ``done=True`` as its
  *terminated* flag; marlax reports truncation (a time limit is never
  termination); ``max_steps = 0`` and ``max_inactivity_steps = 0`` stand
  for the reference's ``None``;
* ties between equally long queues are broken by agent index (above);
* new requests are drawn with JAX random numbers, so the shelf requested
  after a delivery differs from the reference's for the same seed;
* not supported: messages (``msg_bits > 0``), image and dictionary
  observations, normalised coordinates, custom layouts from strings;
* colours, ``permute_obs`` and ``rotate_actions`` are marlax additions (SePS);
  the ``seps2020`` variant departs further, as listed above.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from marlax.envs.core import Discrete, Entities, EnvSpec, EnvState, MultiAgentEnv
from marlax.errors import MarlaxError

LAYOUTS = {"tiny": (1, 3), "small": (2, 3), "medium": (2, 5), "large": (3, 5)}
REWARD_TYPES = ("individual", "global", "two_stage")
VARIANTS = ("marlax", "seps2020")

NOOP, FORWARD, LEFT, RIGHT, TOGGLE_LOAD = range(5)
NUM_ACTIONS = 5

# (dx, dy) of UP, DOWN, LEFT, RIGHT.
DELTAS = np.array([[0, -1], [0, 1], [-1, 0], [1, 0]], np.int32)
# Clockwise order UP -> RIGHT -> DOWN -> LEFT, indexed by direction.
TURN_RIGHT = np.array([3, 2, 0, 1], np.int32)
TURN_LEFT = np.array([2, 3, 1, 0], np.int32)


@struct.dataclass
class WarehouseState(EnvState):
    """Warehouse state; fields and shapes in the module docstring."""

    agent_pos: jax.Array
    agent_dir: jax.Array
    carrying: jax.Array
    has_delivered: jax.Array
    shelf_pos: jax.Array
    shelf_colour: jax.Array
    requests: jax.Array
    inactive_steps: jax.Array


def warehouse_layout(shelf_rows: int, shelf_columns: int, column_height: int):
    """``(highway [H, W] bool, goals [2, 2] (x, y), shelf cells [S, 2] (x, y) row-major)``."""
    h = (column_height + 1) * shelf_rows + 2
    w = 3 * shelf_columns + 1
    y, x = np.mgrid[0:h, 0:w]
    queue = (y > h - (column_height + 3)) & ((x == w // 2 - 1) | (x == w // 2))
    highway = (x % 3 == 0) | (y % (column_height + 1) == 0) | (y == h - 1) | queue
    goals = np.array([[w // 2 - 1, h - 1], [w // 2, h - 1]], np.int32)
    ys, xs = np.nonzero(~highway)
    return highway, goals, np.stack([xs, ys], axis=1).astype(np.int32)


def _lookup(grid: jax.Array, cells: jax.Array) -> jax.Array:
    """``grid`` at ``cells [..., 2]`` (x, y); -1 outside the grid."""
    h, w = grid.shape
    x, y = cells[..., 0], cells[..., 1]
    inside = (x >= 0) & (x < w) & (y >= 0) & (y < h)
    return jnp.where(inside, grid[jnp.clip(y, 0, h - 1), jnp.clip(x, 0, w - 1)], -1)


def occupancy(pos: jax.Array, shape: tuple[int, int]) -> jax.Array:
    """``[H, W]`` int32 grid holding the index of the entity at each cell of ``pos [M, 2]``, else -1."""
    grid = jnp.full(shape, -1, jnp.int32)
    return grid.at[pos[:, 1], pos[:, 0]].set(jnp.arange(pos.shape[0], dtype=jnp.int32))


def resolve_moves(pos: jax.Array, target: jax.Array, agent_grid: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Which agents move: ``(moves [N] bool, ties [] int32)``.

    ``pos``/``target`` ``[N, 2]`` are the agents' cells and intended cells (a
    neighbour or the cell itself), ``agent_grid [H, W]`` the agent index at
    each cell (-1 empty). ``ties`` counts the moving agents that won a
    contested cell against a rival with an equally long queue (the cases
    where the reference's choice is arbitrary). Rules in the module docstring.
    """
    n = pos.shape[0]
    idx = jnp.arange(n, dtype=jnp.int32)
    deltas = jnp.asarray(DELTAS)
    moving = jnp.any(target != pos, axis=-1)
    occupant = agent_grid[target[:, 1], target[:, 0]]
    succ = jnp.where(moving, occupant, idx)
    succ = jnp.where(succ < 0, n, succ)  # index n stands for "an empty cell", a sink
    succ = jnp.concatenate([succ, jnp.array([n], jnp.int32)])

    # Queue length ending at each agent: the movers aiming at an agent's cell
    # stand on its four neighbours, so one round is a [N, 4] gather.
    behind = _lookup(agent_grid, pos[:, None, :] + deltas[None])
    behind_safe = jnp.maximum(behind, 0)
    aims_here = (behind >= 0) & moving[behind_safe] & jnp.all(target[behind_safe] == pos[:, None, :], -1)

    def lengthen(_, depth):
        return 1 + jnp.max(jnp.where(aims_here, depth[behind_safe], 0), axis=1)

    # A rolled loop on purpose: unrolled, XLA fuses the chain of gathers and
    # recomputes each round's inputs (exponential in N on CPU).
    depth = jax.lax.fori_loop(0, n, lengthen, jnp.ones(n, jnp.int32))

    # Contest for each mover's target cell among the movers around that cell.
    rival = _lookup(agent_grid, target[:, None, :] + deltas[None])
    rival_safe = jnp.maximum(rival, 0)
    contest = (
        (rival >= 0)
        & (rival != idx[:, None])
        & moving[rival_safe]
        & jnp.all(target[rival_safe] == target[:, None, :], -1)
        & moving[:, None]
    )
    mine, theirs = depth[:, None], depth[rival_safe]
    beaten = contest & ((theirs > mine) | ((theirs == mine) & (rival_safe < idx[:, None])))
    wins = ~jnp.any(beaten, axis=1)
    tied = jnp.any(contest & (theirs == mine), axis=1)

    # Pointer doubling: after t rounds `ptr` is succ^(2^t) and `clear` is
    # "every contest on the first 2^t cells of my chain is won".
    def double(_, carry):
        clear, ptr = carry
        return clear & clear[ptr], ptr[ptr]

    clear = jnp.concatenate([wins | ~moving, jnp.array([True])])
    rounds = max(1, math.ceil(math.log2(n + 1)))
    clear, ptr = jax.lax.fori_loop(0, rounds, double, (clear, succ))
    reaches_empty = ptr[:n] == n
    on_cycle = jnp.any(ptr[:n, None] == idx[None, :], axis=0)
    head_on = succ[succ[:n]] == idx
    moves = moving & ((reaches_empty & clear[:n]) | (on_cycle & ~head_on))
    ties = jnp.sum(moves & reaches_empty & tied, dtype=jnp.int32)
    return moves, ties


class Warehouse(MultiAgentEnv):
    """Robot warehouse; with ``num_colours > 1`` the coloured warehouse (module docstring)."""

    # How evaluation reduces each info metric over an episode (envs.core.METRIC_KINDS).
    metric_kinds = {"deliveries": "total", "ties": "total"}

    def __init__(
        self,
        layout: str = "tiny",
        num_agents: int = 2,
        request_queue_size: int = 0,
        sensor_range: int = 1,
        max_steps: int = 500,
        max_inactivity_steps: int = 0,
        reward_type: str = "individual",
        num_colours: int = 1,
        permute_obs: bool | None = None,
        rotate_actions: bool = True,
        variant: str = "marlax",
        shelf_rows: int = 0,
        shelf_columns: int = 0,
        column_height: int = 8,
    ):
        """Build the world.

        Args:
            layout: named size in shelf blocks (rows x columns): tiny 1x3, small 2x3, medium 2x5, large 3x5.
            num_agents: N, the robots, from 1 to the number of cells.
            request_queue_size: Q, shelves requested at once, fewer than the shelves; 0 means N.
            sensor_range: observation window radius in cells (a square of side 2r + 1), at least 0.
            max_steps: truncate after this many steps; 0 means never.
            max_inactivity_steps: truncate after this many steps in a row without a delivery; 0 means never.
            reward_type: individual (the deliverer), global (all of the shelf's colour) or two_stage (half
                at delivery, half at the next put-down).
            num_colours: C, colours of agents and shelves, 1 to min(4, N); above 1 the coloured warehouse.
            permute_obs: colours above 0 see the observation in their own fixed order (C > 1); None: true,
                false in seps2020.
            rotate_actions: colour c executes action a as (a + c) % 5, (a - c) % 5 in seps2020 (C > 1).
            variant: marlax (the module docstring's rules) or seps2020 (the SePS authors' C-RWARE of 2020).
            shelf_rows: rows of shelf blocks, replacing the layout's when above 0.
            shelf_columns: columns of shelf blocks (odd), replacing the layout's when above 0.
            column_height: height of a shelf block in cells, at least 1 (8 in every named layout).
        """
        if layout not in LAYOUTS:
            raise MarlaxError(f"rware layout {layout!r} is unknown; allowed: {', '.join(LAYOUTS)}")
        rows, cols = LAYOUTS[layout]
        rows, cols = (shelf_rows or rows), (shelf_columns or cols)
        if rows < 1 or cols < 1 or cols % 2 == 0 or column_height < 1:
            raise MarlaxError(
                f"rware needs shelf_rows >= 1, an odd shelf_columns >= 1 and column_height >= 1; "
                f"got {rows}, {cols}, {column_height}"
            )
        if reward_type not in REWARD_TYPES:
            allowed = ", ".join(REWARD_TYPES)
            raise MarlaxError(f"rware reward_type {reward_type!r} is unknown; allowed: {allowed}")
        if variant not in VARIANTS:
            raise MarlaxError(f"rware variant {variant!r} is unknown; allowed: {', '.join(VARIANTS)}")
        seps2020 = variant == "seps2020"
        if seps2020 and permute_obs:
            raise MarlaxError(
                "rware variant 'seps2020' has no observation permutation (its colours change the "
                "action space only); leave permute_obs unset or false"
            )
        permute_obs = not seps2020 if permute_obs is None else permute_obs
        highway, goals, shelves = warehouse_layout(rows, cols, column_height)
        h, w = highway.shape
        num_shelves = len(shelves)
        if not 1 <= num_agents <= h * w:
            raise MarlaxError(f"rware num_agents must be in 1..{h * w} for this layout, got {num_agents}")
        queue = request_queue_size or num_agents
        if not 1 <= queue < num_shelves:
            got = f"0 (one request per agent: {queue})" if request_queue_size == 0 else str(queue)
            raise MarlaxError(
                f"rware request_queue_size must be in 1..{num_shelves - 1} for this layout ({num_shelves} "
                f"shelves; a delivered request is replaced by a shelf not in the queue), got {got}"
            )
        if sensor_range < 0:
            raise MarlaxError(f"rware sensor_range must be >= 0, got {sensor_range}")
        if max_steps < 0 or max_inactivity_steps < 0:
            raise MarlaxError(
                "rware max_steps and max_inactivity_steps must be >= 0 (0: no limit), "
                f"got {max_steps}, {max_inactivity_steps}"
            )
        if not 1 <= num_colours <= min(4, num_agents):
            raise MarlaxError(
                f"rware num_colours must be in 1..{min(4, num_agents)} (at most 4, at most num_agents), "
                f"got {num_colours}"
            )

        self.layout = layout
        self.grid_shape = (h, w)
        self.sensor_range = sensor_range
        self.max_steps = max_steps
        self.max_inactivity_steps = max_inactivity_steps
        self.reward_type = reward_type
        self.num_colours = num_colours
        self.request_queue_size = queue
        self.num_shelves = num_shelves
        self.highway = highway
        self.goals = goals
        self.shelf_home = shelves
        colours = np.arange(num_agents) * num_colours // num_agents
        self.agent_colour = colours.astype(np.int32)
        self.rotate_actions = rotate_actions and num_colours > 1
        self.variant = variant
        # The seps2020 rules (module docstring): the sign of the action rotation, who may deliver,
        # the per-cell observation and how shelf colours are drawn.
        self.action_shift = -1 if seps2020 else 1
        self.same_colour_delivers = seps2020
        self.cell_directions = not seps2020
        self.independent_shelf_colours = seps2020

        k = 2 * sensor_range + 1
        self._window = np.stack(
            np.meshgrid(
                np.arange(-sensor_range, sensor_range + 1), np.arange(-sensor_range, sensor_range + 1)
            ),
            -1,
        )
        self._window = self._window.reshape(k * k, 2).astype(np.int32)  # row-major (x, y) offsets
        self._colour_features = num_colours if num_colours > 1 else 0
        cell_features = 7 + self._colour_features if self.cell_directions else 2 + num_colours
        obs_dim = 8 + k * k * cell_features
        self.obs_permutation = None  # [N, D]: agent i sees obs[i, obs_permutation[i]]
        if permute_obs and num_colours > 1:
            perms = [np.arange(obs_dim)] + [np.random.default_rng(c).permutation(obs_dim) for c in (1, 2, 3)]
            self.obs_permutation = np.stack([perms[c] for c in colours]).astype(np.int32)
        state_dim = h * w * (2 + self._colour_features) + 7 * num_agents
        self.spec = EnvSpec(
            name="crware-v0" if num_colours > 1 else "rware-v0",
            num_agents=num_agents,
            obs_sizes=(obs_dim,) * num_agents,
            action_spaces=(Discrete(NUM_ACTIONS),) * num_agents,
            agent_types=tuple(int(c) for c in colours),
            episode_limit=max_steps,
            shared_reward=reward_type == "global" and num_colours == 1,
            state_dim=state_dim,
            terminates=False,
        )

    def reset(self, key: jax.Array):
        n, (h, w), s = self.spec.num_agents, self.grid_shape, self.num_shelves
        # One draw of uniforms serves every choice: the top-k of i.i.d. uniforms
        # is a uniformly random ordered sample without replacement.
        u = jax.random.uniform(key, (h * w + n + 2 * s,))
        cells = jax.lax.top_k(u[: h * w], n)[1].astype(jnp.int32)
        agent_dir = jnp.minimum(u[h * w : h * w + n] * 4, 3).astype(jnp.int32)
        requests = jax.lax.top_k(u[h * w + n : h * w + n + s], self.request_queue_size)[1].astype(jnp.int32)
        shelf_colour = jnp.zeros((s,), jnp.int32)
        if self.num_colours > 1 and self.independent_shelf_colours:
            shelf_colour = jnp.minimum(u[h * w + n + s :] * self.num_colours, self.num_colours - 1)
            shelf_colour = shelf_colour.astype(jnp.int32)
        elif self.num_colours > 1:
            shelf_colour = (jnp.argsort(u[h * w + n + s :]) % self.num_colours).astype(jnp.int32)
        state = WarehouseState(
            step=jnp.zeros((), jnp.int32),
            agent_pos=jnp.stack([cells % w, cells // w], axis=1),
            agent_dir=agent_dir,
            carrying=jnp.full((n,), -1, jnp.int32),
            has_delivered=jnp.zeros((n,), jnp.bool_),
            shelf_pos=jnp.asarray(self.shelf_home),
            shelf_colour=shelf_colour,
            requests=requests,
            inactive_steps=jnp.zeros((), jnp.int32),
        )
        return self.observe(state), state

    def step(self, key: jax.Array, state: WarehouseState, actions: jax.Array):
        n, (h, w) = self.spec.num_agents, self.grid_shape
        act = jnp.clip(actions.astype(jnp.int32), 0, NUM_ACTIONS - 1)
        if self.rotate_actions:
            act = (act + self.action_shift * jnp.asarray(self.agent_colour)) % NUM_ACTIONS
        pos, carrying = state.agent_pos, state.carrying
        agent_grid = occupancy(pos, (h, w))
        shelf_grid = occupancy(state.shelf_pos, (h, w))
        loaded = carrying >= 0

        ahead = jnp.clip(pos + jnp.asarray(DELTAS)[state.agent_dir], 0, jnp.array([w - 1, h - 1]))
        target = jnp.where((act == FORWARD)[:, None], ahead, pos)
        there = agent_grid[target[:, 1], target[:, 0]]
        there_loaded = (there >= 0) & loaded[jnp.maximum(there, 0)]
        shelf_there = shelf_grid[target[:, 1], target[:, 0]] >= 0
        stopped = loaded & jnp.any(target != pos, -1) & shelf_there & ~there_loaded
        target = jnp.where(stopped[:, None], pos, target)
        act = jnp.where(stopped, NOOP, act)

        moves, ties = resolve_moves(pos, target, agent_grid)
        new_pos = jnp.where(moves[:, None], target, pos)
        carried_slot = jnp.where(loaded, carrying, self.num_shelves)  # out of range: dropped by the scatter
        shelf_pos = state.shelf_pos.at[carried_slot].set(new_pos, mode="drop")
        turned = jnp.where(act == LEFT, jnp.asarray(TURN_LEFT)[state.agent_dir], state.agent_dir)
        agent_dir = jnp.where(act == RIGHT, jnp.asarray(TURN_RIGHT)[state.agent_dir], turned)

        toggle = act == TOGGLE_LOAD
        under = shelf_grid[pos[:, 1], pos[:, 0]]
        pick = toggle & ~loaded & (under >= 0)
        drop = toggle & loaded & ~jnp.asarray(self.highway)[pos[:, 1], pos[:, 0]]
        carrying = jnp.where(pick, under, jnp.where(drop, -1, carrying))
        reward = jnp.zeros((n,), jnp.float32)
        if self.reward_type == "two_stage":
            reward = reward + 0.5 * (drop & state.has_delivered)
        has_delivered = state.has_delivered & ~drop

        agent_colour = jnp.asarray(self.agent_colour)
        requests = state.requests
        deliveries = jnp.zeros((), jnp.int32)
        # Goals are served one after another: the second goal's new request is
        # drawn from the queue as the first goal left it, as in the reference.
        # A new request is the unqueued shelf with the largest uniform: uniform among them.
        draws = jax.random.uniform(key, (len(self.goals), self.num_shelves))
        for goal, draw in zip(self.goals, draws, strict=True):
            at_goal = jnp.all(new_pos == jnp.asarray(goal), axis=-1)
            shelf = jnp.max(jnp.where(at_goal, carrying, -1))
            slot = requests == shelf
            same_colour = agent_colour == state.shelf_colour[jnp.maximum(shelf, 0)]
            delivered = (shelf >= 0) & jnp.any(slot)
            if self.same_colour_delivers:  # seps2020: another colour's shelf is skipped
                delivered = delivered & jnp.any(at_goal & same_colour)
            queued = jnp.zeros((self.num_shelves,), jnp.bool_).at[requests].set(True)
            fresh = jnp.argmax(jnp.where(queued, -1.0, draw)).astype(jnp.int32)
            requests = jnp.where(delivered & slot, fresh, requests)
            deliverer = at_goal & same_colour & delivered
            if self.reward_type == "individual":
                reward = reward + deliverer
            elif self.reward_type == "global":
                reward = reward + (same_colour & delivered)
            else:
                reward = reward + 0.5 * deliverer
                has_delivered = has_delivered | deliverer
            deliveries = deliveries + delivered

        step = state.step + 1
        inactive = jnp.where(deliveries > 0, 0, state.inactive_steps + 1)
        truncated = jnp.zeros((), jnp.bool_)
        if self.max_steps:
            truncated = truncated | (step >= self.max_steps)
        if self.max_inactivity_steps:
            truncated = truncated | (inactive >= self.max_inactivity_steps)
        state = state.replace(
            step=step,
            agent_pos=new_pos,
            agent_dir=agent_dir,
            carrying=carrying,
            has_delivered=has_delivered,
            shelf_pos=shelf_pos,
            requests=requests,
            inactive_steps=inactive,
        )
        info = {"deliveries": deliveries, "ties": ties}
        terminated = jnp.zeros((), jnp.bool_)
        return self.observe(state), state, reward.astype(jnp.float32), terminated, truncated, info

    def _requested(self, state: WarehouseState) -> jax.Array:
        return jnp.zeros((self.num_shelves,), jnp.bool_).at[state.requests].set(True)

    def _shelf_features(self, state: WarehouseState, shelf_id: jax.Array) -> jax.Array:
        """``[..., 2 (+C)]``: has shelf, requested (, colour one-hot) for shelf indices (-1: none)."""
        has = shelf_id >= 0
        safe = jnp.maximum(shelf_id, 0)
        parts = [has[..., None], (has & self._requested(state)[safe])[..., None]]
        if self._colour_features:
            colour = jax.nn.one_hot(state.shelf_colour[safe], self.num_colours, dtype=jnp.bool_)
            parts.append(colour & has[..., None])
        return jnp.concatenate(parts, axis=-1).astype(jnp.float32)

    def observe(self, state: WarehouseState) -> jax.Array:
        pos, r, (h, w) = state.agent_pos, self.sensor_range, self.grid_shape
        # Occupancy grids padded by the sensor range: cells outside read as empty.
        padded = (h + 2 * r, w + 2 * r)
        cells = pos[:, None, :] + jnp.asarray(self._window + r)[None]  # [N, K, 2] in padded coordinates
        seen_agent = occupancy(pos + r, padded)[cells[..., 1], cells[..., 0]]  # [N, K]
        seen_shelf = occupancy(state.shelf_pos + r, padded)[cells[..., 1], cells[..., 0]]
        has_agent = seen_agent >= 0
        if self.cell_directions:
            seen_dir = jnp.where(has_agent, state.agent_dir[jnp.maximum(seen_agent, 0)], 0)
            per_cell = jnp.concatenate(
                [
                    has_agent[..., None].astype(jnp.float32),
                    jax.nn.one_hot(seen_dir, 4, dtype=jnp.float32),
                    self._shelf_features(state, seen_shelf),
                ],
                axis=-1,
            )  # [N, K, F]
        else:  # seps2020: has agent, shelf colour one-hot (zeros: no shelf), requested
            has_shelf = seen_shelf >= 0
            safe = jnp.maximum(seen_shelf, 0)
            colour = jax.nn.one_hot(state.shelf_colour[safe], self.num_colours, dtype=jnp.bool_)
            per_cell = jnp.concatenate(
                [
                    has_agent[..., None],
                    colour & has_shelf[..., None],
                    (has_shelf & self._requested(state)[safe])[..., None],
                ],
                axis=-1,
            ).astype(jnp.float32)  # [N, K, C + 2]
        own = jnp.concatenate(
            [
                pos.astype(jnp.float32),
                (state.carrying >= 0)[:, None].astype(jnp.float32),
                jax.nn.one_hot(state.agent_dir, 4, dtype=jnp.float32),
                jnp.asarray(self.highway)[pos[:, 1], pos[:, 0]][:, None].astype(jnp.float32),
            ],
            axis=-1,
        )  # [N, 8]
        obs = jnp.concatenate([own, per_cell.reshape(pos.shape[0], -1)], axis=-1)
        if self.obs_permutation is not None:
            obs = jnp.take_along_axis(obs, jnp.asarray(self.obs_permutation), axis=1)
        return obs

    def global_state(self, state: WarehouseState) -> jax.Array:
        shelves = self._shelf_features(state, occupancy(state.shelf_pos, self.grid_shape))  # [H, W, L]
        agents = jnp.concatenate(
            [
                state.agent_pos.astype(jnp.float32),
                jax.nn.one_hot(state.agent_dir, 4, dtype=jnp.float32),
                (state.carrying >= 0)[:, None].astype(jnp.float32),
            ],
            axis=-1,
        )  # [N, 7]
        return jnp.concatenate([shelves.reshape(-1), agents.reshape(-1)])

    def entities(self, state: WarehouseState) -> Entities:
        """``N + S + 2`` entities at ``(x, y)``: the agents (kind 0), the shelves (kind 1),
        the goals (kind 2). Features ``[E, 6 + C]``: direction one-hot (4) and carrying
        (agents), requested (shelves), then the colour one-hot (agents and shelves; ``C``
        colours)."""
        n, s = self.spec.num_agents, self.num_shelves
        c = self.num_colours
        pos = jnp.concatenate([state.agent_pos, state.shelf_pos, jnp.asarray(self.goals)])
        requested = jnp.zeros((s,), jnp.bool_).at[state.requests].set(True)
        agents = jnp.concatenate(
            [
                jax.nn.one_hot(state.agent_dir, 4),
                (state.carrying >= 0)[:, None].astype(jnp.float32),
                jnp.zeros((n, 1)),
                jax.nn.one_hot(jnp.asarray(self.agent_colour), c),
            ],
            axis=-1,
        )
        shelves = jnp.concatenate(
            [
                jnp.zeros((s, 5)),
                requested[:, None].astype(jnp.float32),
                jax.nn.one_hot(state.shelf_colour, c),
            ],
            axis=-1,
        )
        feat = jnp.concatenate([agents, shelves, jnp.zeros((2, 6 + c))])
        return Entities.build(pos, [0] * n + [1] * s + [2] * 2, feat=feat)

    def render(self, state: WarehouseState, ax) -> None:
        from matplotlib.patches import Circle, FancyArrow, Rectangle

        h, w = self.grid_shape
        palette = ["#4a6fa5", "#c0504d", "#9bbb59", "#8064a2"]
        floor = np.where(self.highway, 0.93, 1.0)
        ax.imshow(floor, cmap="gray", vmin=0, vmax=1, extent=(-0.5, w - 0.5, h - 0.5, -0.5))
        for gx, gy in self.goals:
            ax.add_patch(Rectangle((gx - 0.5, gy - 0.5), 1, 1, color="#3c3c3c"))
        requested = np.asarray(self._requested(state))
        shelf_colour = np.asarray(state.shelf_colour)
        for s, (x, y) in enumerate(np.asarray(state.shelf_pos)):
            # Requested shelves are opaque with a gold rim; the others are pale.
            ax.add_patch(
                Rectangle(
                    (x - 0.4, y - 0.4),
                    0.8,
                    0.8,
                    facecolor=palette[shelf_colour[s]],
                    alpha=1.0 if requested[s] else 0.35,
                    linewidth=2,
                    edgecolor="#e6a817" if requested[s] else "none",
                )
            )
        carrying = np.asarray(state.carrying)
        agent_dir = np.asarray(state.agent_dir)
        for i, (x, y) in enumerate(np.asarray(state.agent_pos)):
            edge = palette[self.agent_colour[i]] if self.num_colours > 1 else "black"
            face = "#e8743b" if carrying[i] >= 0 else "#f4f4f4"
            ax.add_patch(Circle((x, y), 0.3, facecolor=face, edgecolor=edge, lw=2))
            dx, dy = DELTAS[agent_dir[i]] * 0.25
            ax.add_patch(FancyArrow(x, y, dx, dy, width=0.05, head_width=0.15, head_length=0.1, color="k"))
        ax.set_xlim(-0.5, w - 0.5)
        ax.set_ylim(h - 0.5, -0.5)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(f"step {int(state.step)}")
