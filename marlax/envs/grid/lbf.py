"""Level-based foraging (LBF): agents with levels load food whose level their summed levels reach.

The rules, observations, rewards and options are those of the ``lbforaging``
package (version 2.0.0, ``ForagingEnv``), written as batched array code over
the agent axis ``[N]`` and the food axis ``[F]``. Where marlax departs from it,
the list at the end of this docstring says how and why.

Grid: ``rows x cols`` cells addressed ``(row, col)``; row 0 is the top
("north"). Each cell holds at most one item of food; food never moves.

Actions ``[N]`` int32: 0 NONE, 1 NORTH (row - 1), 2 SOUTH (row + 1), 3 WEST
(col - 1), 4 EAST (col + 1), 5 LOAD. ``action_mask`` follows the reference's
valid actions: NONE always; a move when the destination is inside the grid and
holds no food (other agents do not block it); LOAD when food lies on one of
the four neighbouring cells. An action the mask forbids (or outside ``0..5``)
is executed as NONE.

One step, in order:

1. Moves. An agent that does NONE or LOAD targets its own cell. An agent whose
   target is also another agent's target stays (so a move onto an agent that
   does NONE or LOAD fails). An agent whose target is the cell of an agent that
   stays, by either rule, also stays, so two agents never share a cell. Swaps
   and rotations of agents through each other's cells succeed.
2. Loading. Each loading agent reaches for its first neighbouring food in the
   order north, south, west, east. The agents reaching for one item load it
   when the sum of their levels is at least its level: each gets
   ``level_i * food_level`` (divided by ``sum of their levels * total level
   of food spawned this episode`` when ``normalize_reward``) and the food is
   removed. Otherwise each of them gets ``-penalty``. Every other reward is 0.
3. ``terminated`` when no food is left; ``truncated`` when ``step >=
   max_steps`` (``max_steps = 0``: never) and not terminated.

State (:class:`LBFState`):
    step ``[]`` int32; player_pos ``[N, 2]`` int32 (row, col); player_level
    ``[N]`` int32; food_pos ``[F, 2]`` int32 (row, col); food_level ``[F]``
    int32, 0 where the slot holds no food (loaded, or never spawned);
    food_total ``[]`` int32, the summed level of the food spawned at reset.

Observation, ``grid_observation=False`` (the reference's vector
observation), ``[N, 3F + 3N]`` float32, or ``[N, 3F + 2N]`` when
``observe_agent_levels=False``. Coordinates are relative to the corner of
agent ``i``'s view, ``lo_i = max(pos_i - sight, 0)`` per axis:

* ``F`` food triplets ``(row, col, level)``: the food inside the view window
  ``lo_i <= pos < min(pos_i + sight + 1, dims)``, in row-major order of
  position, then ``(-1, -1, 0)`` for the unused slots;
* ``N`` player triplets ``(row, col, level)`` (pairs without levels): agent
  ``i`` first, then the other agents it sees in index order, then ``(-1, -1,
  0)`` (``(-1, -1)``). An agent ``j`` is seen when ``0 <= pos_j - lo_i <=
  2 * sight`` on both axes. Near the top and left edges this reaches further
  than the food window (up to ``2 * sight`` cells below or to the right of
  the window's corner), exactly as in the reference.

Observation, ``grid_observation=True``: ``[N, 3 * W * W]`` float32 with
``W = 2 * sight + 1``, the flattened ``[3, W, W]`` window centred on the agent
of three layers: agent levels (1 without ``observe_agent_levels``; where agents
share a cell, the highest-indexed one), food levels, and access (1 for a cell
inside the grid holding neither food nor agent). This follows the layers that
the reference's ``_make_gym_obs`` builds; version 2.0.0 cannot construct its
own environment with this option (its observation space has the wrong shape).

``global_state`` ``[3F + 3N]`` float32: the full state in grid coordinates,
independent of sight and of ``observe_agent_levels`` — each food slot's
``(row, col, level)`` (``(-1, -1, 0)`` when empty), then each agent's
``(row, col, level)`` in index order.

``info``: ``food_loaded`` ``[F]`` bool (loaded this step) and
``collected_fraction`` ``[]`` float32 (share of the spawned food level loaded
so far this episode).

Reset (JAX random numbers, so episodes differ from the reference's for the
same seed; the distributions are the reference's):

* levels: ``fixed_levels`` when given (the same every episode, and then
  ``agent_types`` are these levels), else uniform integers in
  ``[min_player_level, max_player_level]`` (and ``agent_types`` all 0);
* agents: distinct cells, uniformly at random;
* food, one item after another: a uniformly random cell away from the
  border (rows ``1..rows-2``, cols ``1..cols-2``), not under an agent, not
  within the 3x3 block around earlier food nor two cells from it in a straight
  line (so food is pairwise at least three steps apart and no cell neighbours
  two items); a slot stays empty when no cell is left. An item's level is
  uniform in ``[min_food_level, max_level]`` where ``max_level`` is
  ``max_food_level`` or, when that is 0, the sum of the three lowest agent
  levels; with ``force_coop`` every item gets ``max_level``.
* more food than fits: ``num_food`` is the number of slots, and the items
  that find no cell are simply absent (an episode that spawned none ends at
  its first step). Two items never share a 2x2 block of cells, so at most
  ``ceil((rows - 2) / 2) * ceil((cols - 2) / 2)`` ever fit; the reset places
  that many at most and leaves the other slots empty without computing them
  (``num_food = 100`` on 8x8 compiles 9 placements, not 100).

Departures from the reference and why:

* Chained collisions. The reference moves an agent onto a cell whose occupant
  failed to leave (it checks each target cell once), so two agents end up on
  one cell. marlax blocks such moves; ``reference_collisions=True`` restores
  the reference's single pass, cell sharing included. Under random play with
  4 agents on 6x6 this concerns about 1% of steps, and none with 2 agents.
* Loading by an agent next to two items. The reference pops loading agents
  from a Python ``set``: the popped agent picks its first neighbouring food
  and every still-waiting loading agent next to that food joins it, so the
  outcome depends on the set's iteration order. marlax's rule above does not.
  The case cannot arise from either spawner (no cell neighbours two items,
  and food never moves); only hand-built states reach it.
* The reference's neighbour lookup for LOAD skips food in row 0 and column 0,
  which its spawner never uses; marlax looks at all four neighbours.
* The reference reports the time limit as ``done`` (termination); marlax
  reports it as truncation and keeps termination for "all food loaded".
* The reference's player spawner also avoids the cells agents held in the
  previous episode and gives up after 1000 rejected draws; food gives up after
  1000 draws. marlax draws from the allowed cells directly.
* ``sight = 0`` means the whole grid (``sight = max(rows, cols)``, as the
  reference's ids without ``-2s`` set it); the reference's blind ``sight = 0``
  is not offered. ``max_steps = 0`` means no time limit. When
  ``min_food_level`` exceeds the level cap, food gets the cap (the reference
  fails).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from marlax.envs.core import Discrete, Entities, EnvSpec, EnvState, MultiAgentEnv
from marlax.envs.grid import lbf_render
from marlax.errors import MarlaxError

NONE, NORTH, SOUTH, WEST, EAST, LOAD = range(6)
NUM_ACTIONS = 6
# (row, col) offset of each action; NONE and LOAD stay put. The four moves are
# also the reference's order of looking for food to load.
MOVES = np.array([[0, 0], [-1, 0], [1, 0], [0, -1], [0, 1], [0, 0]], np.int32)


@struct.dataclass
class LBFState(EnvState):
    """Level-based foraging state (N agents, F food slots).

    Attributes:
        step: ``[]`` int32 steps taken in the episode.
        player_pos: ``[N, 2]`` int32 (row, col).
        player_level: ``[N]`` int32, at least 1.
        food_pos: ``[F, 2]`` int32 (row, col); meaningless where ``food_level == 0``.
        food_level: ``[F]`` int32, 0 for an empty slot.
        food_total: ``[]`` int32 summed level of the food spawned at reset (reward normaliser).
    """

    player_pos: jax.Array
    player_level: jax.Array
    food_pos: jax.Array
    food_level: jax.Array
    food_total: jax.Array


class LevelBasedForaging(MultiAgentEnv):
    """Level-based foraging on a grid (see the module docstring for rules, layouts and departures).

    The defaults are ``Foraging-8x8-2p-3f-v3``: an 8x8 grid, 2 agents of level
    1-2, 3 food items, full sight, no forced cooperation, normalised rewards,
    50 steps.
    """

    # How evaluation reduces each info metric over an episode (envs.core.METRIC_KINDS); food_loaded
    # is per food slot ([F]), so evaluation, which reduces scalars only, leaves it out.
    metric_kinds = {"collected_fraction": "mean"}
    demo_script = "collect"  # envs.scripted: walk to the nearest food the agents can load, load it

    def __init__(
        self,
        size: int = 8,
        num_agents: int = 2,
        num_food: int = 3,
        sight: int = 0,
        min_player_level: int = 1,
        max_player_level: int = 2,
        min_food_level: int = 1,
        max_food_level: int = 0,
        force_coop: bool = False,
        penalty: float = 0.0,
        normalize_reward: bool = True,
        observe_agent_levels: bool = True,
        grid_observation: bool = False,
        max_steps: int = 50,
        fixed_levels: tuple[int, ...] = (),
        reference_collisions: bool = False,
        cols: int = 0,
    ):
        """Build the world.

        Args:
            size: grid rows (and columns unless ``cols`` is set), at least 3.
            num_agents: N, at least 1 and at most the number of cells less one (a cell for food).
            num_food: F, the food slots (of the observation): items spawned per episode as room allows.
            sight: view radius in cells; 0 means the whole grid.
            min_player_level: lowest level drawn for an agent.
            max_player_level: highest level drawn for an agent.
            min_food_level: lowest food level.
            max_food_level: highest food level; 0 means the sum of the three lowest agent levels.
            force_coop: every food gets the highest level (usually needs several agents).
            penalty: subtracted from each agent of a failed load.
            normalize_reward: divide rewards so that an episode's rewards sum to 1.
            observe_agent_levels: agents see levels (player triplets rather than pairs).
            grid_observation: three-layer window observation instead of the vector.
            max_steps: truncate after this many steps; 0 means never.
            fixed_levels: each agent's level for every episode; empty means draw levels.
            reference_collisions: resolve moves in lbforaging's single pass (agents may share cells).
            cols: grid columns when not square; 0 means ``size``.
        """
        rows, width = int(size), int(cols) if cols else int(size)
        if rows < 3 or width < 3:
            raise MarlaxError(f"lbf: the grid needs at least 3 rows and 3 columns, got {rows}x{width}")
        if not 1 <= num_agents < rows * width:
            raise MarlaxError(
                f"lbf: num_agents must be in 1..{rows * width - 1} for a {rows}x{width} grid (one cell at "
                f"least stays free, or food could never spawn), got {num_agents}"
            )
        if num_food < 1:
            raise MarlaxError(f"lbf: num_food must be at least 1, got {num_food}")
        if sight < 0:
            raise MarlaxError(f"lbf: sight must be 0 (whole grid) or positive, got {sight}")
        if not 1 <= min_player_level <= max_player_level:
            raise MarlaxError(
                f"lbf: need 1 <= min_player_level <= max_player_level, got {min_player_level}, "
                f"{max_player_level}"
            )
        if min_food_level < 1:
            raise MarlaxError(f"lbf: min_food_level must be at least 1, got {min_food_level}")
        if max_food_level and max_food_level < min_food_level:
            raise MarlaxError(
                f"lbf: max_food_level must be 0 (automatic) or at least min_food_level {min_food_level}, "
                f"got {max_food_level}"
            )
        if penalty < 0:
            raise MarlaxError(f"lbf: penalty must be non-negative, got {penalty}")
        if max_steps < 0:
            raise MarlaxError(f"lbf: max_steps must be 0 (no limit) or positive, got {max_steps}")
        fixed = tuple(int(v) for v in fixed_levels)
        if fixed and (len(fixed) != num_agents or min(fixed) < 1):
            raise MarlaxError(
                f"lbf: fixed_levels must be empty or {num_agents} levels of at least 1, got {fixed}"
            )
        self.rows, self.cols = rows, width
        self.n, self.f = int(num_agents), int(num_food)
        # Food slots the reset fills: no two items share a 2x2 block of the interior, so at most one
        # per block fits and the slots beyond stay empty whatever the draw.
        self.max_placed = min(self.f, -(-(rows - 2) // 2) * -(-(width - 2) // 2))
        self.sight = int(sight) if sight else max(rows, width)
        self.min_player_level, self.max_player_level = int(min_player_level), int(max_player_level)
        self.min_food_level, self.max_food_level = int(min_food_level), int(max_food_level)
        self.force_coop = bool(force_coop)
        self.penalty = float(penalty)
        self.normalize_reward = bool(normalize_reward)
        self.observe_agent_levels = bool(observe_agent_levels)
        self.grid_observation = bool(grid_observation)
        self.max_steps = int(max_steps)
        self.fixed_levels = fixed
        self.reference_collisions = bool(reference_collisions)
        if self.grid_observation:
            window = 2 * self.sight + 1
            obs_size = 3 * window * window
        else:
            obs_size = 3 * self.f + (3 if self.observe_agent_levels else 2) * self.n
        self.spec = EnvSpec(
            name="lbf-v0",
            num_agents=self.n,
            obs_sizes=(obs_size,) * self.n,
            action_spaces=(Discrete(NUM_ACTIONS),) * self.n,
            agent_types=fixed if fixed else (0,) * self.n,
            episode_limit=self.max_steps,
            shared_reward=False,
            state_dim=3 * self.f + 3 * self.n,
        )

    def reset(self, key: jax.Array) -> tuple[jax.Array, LBFState]:
        n, f, rows, cols = self.n, self.f, self.rows, self.cols
        cells = rows * cols
        # One draw for the whole reset: a random priority per cell for the agents and another for
        # the food, and one number per level. The N highest agent priorities are N distinct cells,
        # uniformly at random; each food item takes the allowed cell of highest priority, which is
        # uniform over the cells still allowed (the priorities are exchangeable given the earlier
        # picks). Masked maxima compile to a few kernels where cumulative-count picks took dozens.
        u = jax.random.uniform(key, (2 * cells + n + f,))
        agent_u, food_u = u[:cells], u[cells : 2 * cells]
        level_u, food_level_u = u[2 * cells : 2 * cells + n], u[2 * cells + n :]
        if self.fixed_levels:
            levels = jnp.asarray(self.fixed_levels, jnp.int32)
        else:
            span = self.max_player_level - self.min_player_level + 1
            draw = jnp.floor(level_u * span).astype(jnp.int32)
            levels = self.min_player_level + jnp.minimum(draw, span - 1)

        _, agent_cells = jax.lax.top_k(agent_u, n)
        player_pos = jnp.stack([agent_cells // cols, agent_cells % cols], axis=-1).astype(jnp.int32)  # [N, 2]
        free = jnp.ones((cells,), jnp.bool_).at[agent_cells].set(False)

        cap = self.max_food_level if self.max_food_level else jnp.sum(jnp.sort(levels)[:3])
        low = cap if self.force_coop else jnp.minimum(self.min_food_level, cap)
        grid_r, grid_c = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
        grid_r, grid_c = jnp.asarray(grid_r.reshape(-1)), jnp.asarray(grid_c.reshape(-1))  # [R*C]
        interior = (grid_r >= 1) & (grid_r <= rows - 2) & (grid_c >= 1) & (grid_c <= cols - 2)

        def place_food(allowed, level_u):
            cell = jnp.argmax(jnp.where(allowed, food_u, -1.0))
            ok = allowed[cell]
            level = jnp.minimum(low + jnp.floor(level_u * (cap - low + 1)).astype(jnp.int32), cap)
            row, col = cell // cols, cell % cols
            dr, dc = jnp.abs(grid_r - row), jnp.abs(grid_c - col)
            near = ((dr <= 1) & (dc <= 1)) | ((dr == 0) & (dc == 2)) | ((dc == 0) & (dr == 2))
            allowed = jnp.where(ok, allowed & ~near, allowed)
            return allowed, (jnp.stack([row, col]).astype(jnp.int32), jnp.where(ok, level, 0))

        placed = self.max_placed
        _, (food_pos, food_level) = jax.lax.scan(
            place_food, interior & free, food_level_u[:placed], unroll=True
        )
        if placed < f:  # slots that nothing can fill: empty, at (0, 0) as an unfilled slot is
            food_pos = jnp.concatenate([food_pos, jnp.zeros((f - placed, 2), jnp.int32)])
            food_level = jnp.concatenate([food_level, jnp.zeros((f - placed,), food_level.dtype)])
        state = LBFState(
            step=jnp.zeros((), jnp.int32),
            player_pos=player_pos,
            player_level=levels,
            food_pos=food_pos,
            food_level=food_level.astype(jnp.int32),
            food_total=jnp.sum(food_level).astype(jnp.int32),
        )
        return self.observe(state), state

    def _neighbours(self, state: LBFState) -> tuple[jax.Array, jax.Array]:
        """``(inside [N, 4], food [N, 4, F])``: each move's cell is in the grid; which food it holds."""
        target = state.player_pos[:, None, :] + jnp.asarray(MOVES[1:5])[None]  # [N, 4, 2]
        inside = (target >= 0).all(-1) & (target[..., 0] < self.rows) & (target[..., 1] < self.cols)
        same = (target[:, :, None, :] == state.food_pos[None, None, :, :]).all(-1)  # [N, 4, F]
        return inside, same & (state.food_level > 0)[None, None, :]

    def action_mask(self, state: LBFState) -> jax.Array:
        return self._mask(*self._neighbours(state))

    def _mask(self, inside: jax.Array, food: jax.Array) -> jax.Array:
        has_food = food.any(-1)  # [N, 4]
        stay = jnp.ones((self.n, 1), jnp.bool_)
        return jnp.concatenate([stay, inside & ~has_food, has_food.any(-1, keepdims=True)], axis=-1)

    def _moves(self, pos: jax.Array, actions: jax.Array) -> jax.Array:
        """``[N]`` bool: which agents' moves succeed (collision rules of the module docstring)."""
        n = self.n
        target = pos + jnp.asarray(MOVES)[actions]  # [N, 2]
        shared = (target[:, None, :] == target[None, :, :]).all(-1).sum(-1) > 1  # [N]
        moving = (actions >= NORTH) & (actions <= EAST) & ~shared
        if self.reference_collisions or n == 1:
            return moving
        # occ[i, j]: agent i moves onto agent j's cell. Movers form chains and cycles
        # through occupied cells; a chain ending at an agent that stays is blocked.
        occ = (target[:, None, :] == pos[None, :, :]).all(-1) & ~jnp.eye(n, dtype=jnp.bool_)
        occ = occ & moving[:, None]
        blocked = (occ & ~moving[None, :]).any(-1)
        follows = occ & moving[None, :]
        # status: 1 moves, -1 stays, 0 decided by the agent it follows.
        status = jnp.where(~moving | blocked, -1, jnp.where(follows.any(-1), 0, 1))
        succ = jnp.where(follows.any(-1), jnp.argmax(follows, axis=-1), jnp.arange(n))

        def jump(_, carry):
            status, succ = carry
            return jnp.where(status == 0, status[succ], status), succ[succ]

        # Pointer doubling: after k rounds every agent has looked 2^k - 1 links ahead.
        status, _ = jax.lax.fori_loop(0, (n - 1).bit_length(), jump, (status, succ), unroll=True)
        return moving & (status >= 0)  # still 0: a cycle of movers, which all move

    def step(self, key: jax.Array, state: LBFState, actions: jax.Array):
        actions = jnp.asarray(actions, jnp.int32)
        inside, food = self._neighbours(state)
        mask = self._mask(inside, food)
        known = (actions >= 0) & (actions < NUM_ACTIONS)
        allowed = jnp.take_along_axis(mask, jnp.clip(actions, 0, NUM_ACTIONS - 1)[:, None], axis=1)[:, 0]
        actions = jnp.where(known & allowed, actions, NONE)

        moving = self._moves(state.player_pos, actions)
        target = state.player_pos + jnp.asarray(MOVES)[actions]
        player_pos = jnp.where(moving[:, None], target, state.player_pos)

        # Loading agents do not move, so the neighbours seen before the move still hold.
        first = jnp.argmax(food.any(-1), axis=-1)  # [N]: first direction with food
        reach = jnp.take_along_axis(food, first[:, None, None], axis=1)[:, 0, :]  # [N, F]
        reach = reach & (actions == LOAD)[:, None]
        levels = state.player_level
        group_level = jnp.sum(jnp.where(reach, levels[:, None], 0), axis=0)  # [F]
        attempted = reach.any(0)
        loaded = attempted & (group_level >= state.food_level)  # [F]
        gain = levels[:, None] * state.food_level[None, :]  # [N, F]
        if self.normalize_reward:
            scale = group_level * jnp.maximum(state.food_total, 1)
            gain = gain.astype(jnp.float32) / jnp.maximum(scale, 1).astype(jnp.float32)[None, :]
        per_food = jnp.where(loaded[None, :], gain.astype(jnp.float32), -self.penalty)
        reward = jnp.sum(jnp.where(reach, per_food, 0.0), axis=-1).astype(jnp.float32)  # [N]

        food_level = jnp.where(loaded, 0, state.food_level)
        new = state.replace(step=state.step + 1, player_pos=player_pos, food_level=food_level)
        terminated = jnp.all(food_level == 0)
        truncated = jnp.logical_and(self.max_steps > 0, new.step >= self.max_steps) & ~terminated
        left = jnp.sum(food_level).astype(jnp.float32)
        info = {
            "food_loaded": loaded,
            "collected_fraction": 1.0 - left / jnp.maximum(state.food_total, 1).astype(jnp.float32),
        }
        return self.observe(new), new, reward, terminated, truncated, info

    def distance_to_goal(self, state: LBFState) -> jax.Array:
        """``[]`` float32: the sum over the food left of how far the team is from loading it.

        For each remaining item: the Manhattan distance of the farthest of the nearest agents
        whose levels together reach its level (the agents that can load it, nearest first; all
        agents when even all of them cannot). An agent never stands on food, so each item left
        adds at least 1 and the distance is 0 exactly when all food is loaded (the goal). A sum,
        not a mean, so that loading any item brings the state closer.
        """
        gap = jnp.abs(state.food_pos[:, None, :] - state.player_pos[None, :, :]).sum(-1)  # [F, N]
        order = jnp.argsort(gap, axis=1)
        near = jnp.take_along_axis(gap, order, axis=1)  # [F, N] nearest first
        levels = jnp.cumsum(state.player_level[order], axis=1)  # [F, N] summed levels of the nearest
        enough = levels >= state.food_level[:, None]
        first = jnp.where(enough.any(1), jnp.argmax(enough, axis=1), self.n - 1)
        reach = jnp.take_along_axis(near, first[:, None], axis=1)[:, 0]
        return jnp.sum(jnp.where(state.food_level > 0, reach, 0)).astype(jnp.float32)

    def start_from(self, state: LBFState) -> tuple[jax.Array, LBFState]:
        """An episode from ``state`` with its step count at 0; ``food_total`` (the reward
        normaliser) stays the recorded episode's, so rewards count as in the episode it came from."""
        state = state.replace(step=jnp.zeros((), jnp.int32))
        return self.observe(state), state

    def observe(self, state: LBFState) -> jax.Array:
        if self.grid_observation:
            return self._grid_obs(state)
        return self._vector_obs(state)

    def _vector_obs(self, state: LBFState) -> jax.Array:
        n, f, s = self.n, self.f, self.sight
        dims = jnp.asarray([self.rows, self.cols])
        pos = state.player_pos
        lo = jnp.maximum(pos - s, 0)  # [N, 2] corner of each view
        hi = jnp.minimum(pos + s + 1, dims)

        rel_food = state.food_pos[None, :, :] - lo[:, None, :]  # [N, F, 2]
        seen_food = (state.food_pos[None] >= lo[:, None]).all(-1) & (state.food_pos[None] < hi[:, None]).all(
            -1
        )
        seen_food = seen_food & (state.food_level > 0)[None, :]
        order = rel_food[..., 0] * (2 * s + 1) + rel_food[..., 1]  # row-major rank key within the view
        food_slots = self._slots(seen_food, order, f)  # [N, F(item), F(slot)]
        food_vals = jnp.concatenate(
            [rel_food, jnp.broadcast_to(state.food_level[None, :, None], (n, f, 1))], -1
        ).astype(jnp.float32)  # [N, F, 3]
        food_obs = self._fill(food_slots, food_vals, jnp.asarray([-1.0, -1.0, 0.0]))  # [N, F, 3]

        rel_pl = pos[None, :, :] - lo[:, None, :]  # [N, N, 2]
        seen_pl = (rel_pl >= 0).all(-1) & (rel_pl <= 2 * s).all(-1)
        ids = jnp.arange(n)
        order = jnp.where(ids[None, :] == ids[:, None], 0, ids[None, :] + 1)  # self first, then index order
        pl_slots = self._slots(seen_pl, order, n)  # [N, N(agent), N(slot)]
        if self.observe_agent_levels:
            levels = jnp.broadcast_to(state.player_level[None, :, None], (n, n, 1))
            pl_vals, pad = jnp.concatenate([rel_pl, levels], -1), jnp.asarray([-1.0, -1.0, 0.0])
        else:
            pl_vals, pad = rel_pl, jnp.asarray([-1.0, -1.0])
        pl_obs = self._fill(pl_slots, pl_vals.astype(jnp.float32), pad)
        return jnp.concatenate([food_obs.reshape(n, -1), pl_obs.reshape(n, -1)], -1)

    @staticmethod
    def _slots(seen: jax.Array, order: jax.Array, num_slots: int) -> jax.Array:
        """``[N, M, K]`` one-hot slot of each seen item: its rank by ``order`` among the seen items."""
        before = seen[:, None, :] & (order[:, None, :] < order[:, :, None])  # [N, M, M]
        rank = before.sum(-1)  # [N, M]
        return seen[..., None] & (rank[..., None] == jnp.arange(num_slots))

    @staticmethod
    def _fill(slots: jax.Array, values: jax.Array, pad: jax.Array) -> jax.Array:
        """``[N, K, V]`` values moved into their slots; ``pad`` where a slot is unused."""
        placed = jnp.einsum("nmk,nmv->nkv", slots.astype(jnp.float32), values)
        return jnp.where(slots.any(1)[..., None], placed, pad)

    def _grid_obs(self, state: LBFState) -> jax.Array:
        n, s = self.n, self.sight
        offsets = np.stack(np.meshgrid(np.arange(-s, s + 1), np.arange(-s, s + 1), indexing="ij"), -1)
        cells = state.player_pos[:, None, :] + jnp.asarray(offsets.reshape(-1, 2))[None]  # [N, W*W, 2]
        inside = (cells >= 0).all(-1) & (cells[..., 0] < self.rows) & (cells[..., 1] < self.cols)
        at_pl = (cells[:, :, None, :] == state.player_pos[None, None, :, :]).all(-1)  # [N, W*W, N]
        top = jnp.max(jnp.where(at_pl, jnp.arange(n), -1), axis=-1)  # highest-indexed agent on the cell
        agent_value = state.player_level if self.observe_agent_levels else jnp.ones((n,), jnp.int32)
        agents = jnp.where(top >= 0, agent_value[jnp.maximum(top, 0)], 0)
        at_food = (cells[:, :, None, :] == state.food_pos[None, None, :, :]).all(-1) & (state.food_level > 0)
        foods = jnp.sum(jnp.where(at_food, state.food_level, 0), axis=-1)
        access = inside & (top < 0) & ~at_food.any(-1)
        layers = jnp.stack([agents, foods, access], axis=1).astype(jnp.float32)  # [N, 3, W*W]
        return layers.reshape(n, -1)

    def global_state(self, state: LBFState) -> jax.Array:
        present = (state.food_level > 0)[:, None]
        food = jnp.concatenate([jnp.where(present, state.food_pos, -1), state.food_level[:, None]], -1)
        players = jnp.concatenate([state.player_pos, state.player_level[:, None]], -1)
        return jnp.concatenate([food.reshape(-1), players.reshape(-1)]).astype(jnp.float32)

    def entities(self, state: LBFState) -> Entities:
        """``N + F`` entities at ``(row, col)``: the agents (kind 0), then the food slots
        (kind 1, absent once eaten); feature: the level ``[E, 1]``."""
        n, f = self.spec.num_agents, state.food_level.shape[0]
        pos = jnp.concatenate([state.player_pos, state.food_pos])
        level = jnp.concatenate([state.player_level, state.food_level])[:, None]
        present = jnp.concatenate([jnp.ones((n,), jnp.bool_), state.food_level > 0])
        return Entities.build(pos, [0] * n + [1] * f, feat=level, present=present)

    def render(self, state: LBFState, ax) -> None:
        lbf_render.draw_lbf(
            ax,
            (self.rows, self.cols),
            np.asarray(state.player_pos),
            np.asarray(state.player_level),
            np.asarray(state.food_pos),
            np.asarray(state.food_level),
            sight=self.sight if self.sight < max(self.rows, self.cols) else 0,
            title=f"step {int(state.step)}",
        )
