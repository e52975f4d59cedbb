"""Area coverage (cooperative cleaning): robots with a forward view cone clean every free tile."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from marlax.envs.core import Discrete, Entities, EnvSpec, EnvState, MultiAgentEnv
from marlax.envs.grid import coverage_maps
from marlax.errors import MarlaxError

STOP, FORWARD, TURN_LEFT, TURN_RIGHT = 0, 1, 2, 3
NUM_ACTIONS = 4

# Tile codes of the observation.
OUTSIDE, SELF, AGENT_SAME, AGENT_RIGHT, AGENT_LEFT, AGENT_BACK, WALL, COVERED, SEEN, UNKNOWN = range(10)
NUM_CODES = 10

# Headings turn clockwise: 0 up (row - 1), 1 right (col + 1), 2 down, 3 left.
DIRS = np.array([[-1, 0], [0, 1], [1, 0], [0, -1]], np.int32)
# Code of another agent by its heading relative to the observer's, ``(h_other - h_self) % 4``.
REL_CODES = np.array([AGENT_SAME, AGENT_RIGHT, AGENT_BACK, AGENT_LEFT], np.int32)
OBSERVATIONS = ("cone", "egocentric")


def rotate(offsets: jax.Array, heading: jax.Array) -> jax.Array:
    """Turn ``[..., 2]`` (row, col) offsets given in the facing-up frame to a world ``heading``.

    One clockwise quarter turn maps ``(dr, dc)`` to ``(dc, -dr)``: ahead ``(-1, 0)``
    becomes right ``(0, 1)``.
    """
    dr, dc = offsets[..., 0], offsets[..., 1]
    heading = heading % 4
    rows = jnp.select([heading == 0, heading == 1, heading == 2], [dr, dc, -dr], -dc)
    cols = jnp.select([heading == 0, heading == 1, heading == 2], [dc, -dr, -dc], dr)
    return jnp.stack([rows, cols], axis=-1)


@struct.dataclass
class CoverageState(EnvState):
    """Area coverage state (H, W the grid, N the agents).

    Attributes:
        step: ``[]`` int32 steps taken in the episode.
        walls: ``[H, W]`` bool impassable tiles.
        covered: ``[H, W]`` bool tiles some agent has cleaned (stood on).
        pos: ``[N, 2]`` int32 (row, col) of each agent; always distinct free tiles.
        heading: ``[N]`` int32 in ``0..3`` (up, right, down, left).
        memory: ``[N, H, W]`` int8 each agent's map: the code (wall 6, covered 7,
            seen-not-covered 8) a tile had when last seen, unknown 9 if never seen.
    """

    walls: jax.Array
    covered: jax.Array
    pos: jax.Array
    heading: jax.Array
    memory: jax.Array


class AreaCoverage(MultiAgentEnv):
    """Cooperative cleaning: N robots cover every reachable tile of a grid with walls.

    Actions ``[N]`` int32: 0 stop, 1 move forward, 2 turn 90 degrees left,
    3 turn 90 degrees right. A move into a wall or off the grid fails (wall
    collision). Moves are resolved together: agents that move into one cell,
    swap cells, or enter a cell whose agent stays, all stay where they were
    (agent collision, for each agent whose move failed), repeated until no
    conflict remains; an agent may enter a cell its agent leaves in the same
    step (so four agents may turn round a 2 x 2 block). Turning and moving are
    separate actions. The tile an agent stands on is covered; start tiles are
    covered at reset.

    Reward ``[N]``, per agent ``i`` (the paper's appendix values, each an option):
    ``new_tile_reward`` (+5) when ``i`` moves onto an uncovered tile,
    ``revisit_reward`` (-0.01) when it moves onto a covered one,
    ``agent_collision_reward`` (-2) and ``wall_collision_reward`` (-1) when its
    move fails, plus a team part every agent receives: ``step_reward`` (-0.05)
    each step and ``completion_reward`` (+100) on the step that covers the last
    free tile. That step terminates the episode; ``max_steps`` truncates it.
    Stopping and turning earn only the time penalty (standing still is not a
    revisit). The paper's main text gives -0.1 for a revisit, its appendix
    -0.01; the appendix value is the default.

    View: each agent sees its own tile and a ``view_width``-wide block of
    ``view_depth`` rows ahead of it (default 3 x 1: the three tiles in front);
    walls do not block sight. Each agent keeps its own map of what it has seen
    (``shared_map``: one team map merged from every cone).

    Observation ``[N, D]`` float32 of integer tile codes: 0 outside the grid,
    1 the agent itself, 2-5 another agent in view facing the same way / to the
    observer's right / left / back, 6 wall, 7 covered, 8 seen not covered,
    9 unknown (tiles keep the code they had when last seen).

    * ``observation="cone"``: the agent's map in the world frame, row-major
      ``[H * W]`` codes, then its heading one-hot ``[4]``; ``D = H * W + 4``.
    * ``observation="egocentric"``: the map padded with 0, rotated so the agent
      faces up and cropped to ``(2 r + 1)^2`` tiles centred on it, row-major
      codes only; ``r = crop_radius`` (0 picks ``max(H, W) - 1`` so the whole grid
      stays in view from any tile); ``D = (2 r + 1)^2``.

    Maps: with ``random_map`` false the walls and start poses are drawn once,
    on the host, from ``map_seed`` (``random_start`` redraws the starts each
    episode); with ``random_map`` true every reset draws both in JAX: a fresh map,
    or with ``map_pool = K`` one of K maps fixed by ``map_seed`` (map ``i`` from
    ``fold_in(PRNGKey(map_seed), i)``), and with ``heldout_maps`` one of the K
    maps after those (``K <= i < 2K``), never in the training pool: train on
    the pool and evaluate with ``train.eval_options: {heldout_maps: true}``
    for coverage on unseen maps. Starts are drawn at every reset either way.
    ``round(wall_density * H * W)`` tiles become walls, then every tile cut off
    from the largest free region becomes a wall too, so every free tile is
    reachable (:mod:`marlax.envs.grid.coverage_maps`). :meth:`init_state`
    builds the start of an episode on any given map.

    ``global_state`` ``[2 H W + 6 N]``: walls, covered (row-major), then per agent
    row / H, col / W and heading one-hot. ``info``: ``coverage`` (covered share of
    free tiles), ``agent_collisions`` and ``wall_collisions`` (failed moves this
    step, int32), ``success`` (all covered) and ``steps_to_cover`` (float32, a
    per-step term whose mean over an episode is its steps to full coverage, the
    episode limit if never covered: :func:`steps_to_cover_term`). All agents are
    of one type. :meth:`render_trajectory` draws a whole episode (paths, covered
    tiles, which agent covered each tile first).
    """

    # How evaluation reduces each info metric over an episode (envs.core.METRIC_KINDS): covering the
    # map is an event; collisions are counted; steps_to_cover is built so that its mean is the count.
    metric_kinds = {
        "coverage": "mean",
        "agent_collisions": "total",
        "wall_collisions": "total",
        "success": "rate",
        "steps_to_cover": "mean",
    }

    def __init__(
        self,
        height: int = 5,
        width: int = 5,
        num_agents: int = 3,
        wall_density: float = 0.2,
        random_map: bool = False,
        random_start: bool = False,
        map_seed: int = 0,
        map_pool: int = 0,
        heldout_maps: bool = False,
        observation: str = "cone",
        view_depth: int = 1,
        view_width: int = 3,
        crop_radius: int = 0,
        shared_map: bool = False,
        max_steps: int = 100,
        new_tile_reward: float = 5.0,
        revisit_reward: float = -0.01,
        agent_collision_reward: float = -2.0,
        wall_collision_reward: float = -1.0,
        completion_reward: float = 100.0,
        step_reward: float = -0.05,
    ):
        """Build the world.

        Args:
            height: H, grid rows, at least 1.
            width: W, grid columns, at least 1.
            num_agents: N, the robots, at least 1 and at most H * W less the walls.
            wall_density: share of the tiles made walls, in [0, 1) (tiles cut off become walls too).
            random_map: every reset draws a map and starts in JAX; false: one map drawn from map_seed.
            random_start: redraw the start poses on the fixed map every reset.
            map_seed: seed of the fixed map, or of the map pool, at least 0.
            map_pool: K > 0: each reset picks one of K maps fixed by map_seed (needs random_map); 0: fresh.
            heldout_maps: pick among the K maps after the pool instead, never trained on (needs map_pool).
            observation: cone (the agent's map in the world frame, and heading) or egocentric (rotated crop).
            view_depth: rows of the view cone ahead of the agent, at least 0 (0: its own tile only).
            view_width: tiles across the view cone, a positive odd number.
            crop_radius: r of the egocentric (2r + 1) x (2r + 1) crop; 0 means max(H, W) - 1 (whole grid).
            shared_map: one team map merged from every view cone, instead of a map per agent.
            max_steps: truncate after this many steps, at least 1.
            new_tile_reward: paid to an agent that moves onto an uncovered tile.
            revisit_reward: paid to an agent that moves onto a covered tile.
            agent_collision_reward: paid to an agent whose move another agent blocks.
            wall_collision_reward: paid to an agent that drives into a wall or off the grid.
            completion_reward: paid to every agent on the step that covers the last free tile.
            step_reward: paid to every agent every step.
        """
        if height < 1 or width < 1:
            raise MarlaxError(f"coverage: height and width must be at least 1, got {height}x{width}")
        if num_agents < 1:
            raise MarlaxError(f"coverage: num_agents must be at least 1, got {num_agents}")
        if not 0.0 <= wall_density < 1.0:
            raise MarlaxError(f"coverage: wall_density must be in [0, 1), got {wall_density}")
        num_walls = int(round(wall_density * height * width))
        if height * width - num_walls < num_agents:
            raise MarlaxError(
                f"coverage: {num_agents} agents do not fit on {height}x{width} with {num_walls} walls; "
                "lower num_agents or wall_density"
            )
        if observation not in OBSERVATIONS:
            allowed = ", ".join(OBSERVATIONS)
            raise MarlaxError(f"coverage: observation {observation!r} is not one of {allowed}")
        if view_depth < 0:
            raise MarlaxError(f"coverage: view_depth must be at least 0, got {view_depth}")
        if view_width < 1 or view_width % 2 == 0:
            raise MarlaxError(f"coverage: view_width must be a positive odd number, got {view_width}")
        if crop_radius < 0:
            raise MarlaxError(f"coverage: crop_radius must be at least 0 (0: whole grid), got {crop_radius}")
        if max_steps < 1:
            raise MarlaxError(f"coverage: max_steps must be at least 1, got {max_steps}")
        if map_seed < 0:
            raise MarlaxError(f"coverage: map_seed must be at least 0, got {map_seed}")
        if map_pool < 0:
            raise MarlaxError(
                f"coverage: map_pool must be at least 0 (0: a fresh map every reset), got {map_pool}"
            )
        if (map_pool or heldout_maps) and not random_map:
            raise MarlaxError(
                "coverage: map_pool and heldout_maps choose among random maps; set random_map=true"
            )
        if heldout_maps and not map_pool:
            raise MarlaxError(
                "coverage: heldout_maps needs map_pool (the maps held out are those outside it)"
            )
        self.map_seed, self.map_pool, self.heldout_maps = int(map_seed), int(map_pool), bool(heldout_maps)
        self.height, self.width, self.n = int(height), int(width), int(num_agents)
        self.num_walls = num_walls
        self.random_map, self.random_start = bool(random_map), bool(random_start)
        self.observation = observation
        self.shared_map = bool(shared_map)
        self.max_steps = int(max_steps)
        self.rewards = (new_tile_reward, revisit_reward, agent_collision_reward, wall_collision_reward)
        self.completion_reward, self.step_reward = float(completion_reward), float(step_reward)
        half = view_width // 2
        ahead = [(-d, c) for d in range(1, view_depth + 1) for c in range(-half, half + 1)]
        self.view_offsets = np.array([(0, 0), *ahead], np.int32)  # [K, 2], facing up
        self.crop_radius = int(crop_radius) or max(self.height, self.width) - 1
        side = 2 * self.crop_radius + 1
        grid = np.stack(np.meshgrid(np.arange(side), np.arange(side), indexing="ij"), axis=-1)
        self.crop_offsets = (grid - self.crop_radius).reshape(-1, 2).astype(np.int32)  # [C*C, 2]

        shape = (self.height, self.width)
        self.fixed_walls, self.fixed_pos, self.fixed_heading = coverage_maps.fixed_map(
            map_seed, shape, num_walls, self.n
        )

        hw = self.height * self.width
        obs_size = hw + 4 if observation == "cone" else side * side
        self.spec = EnvSpec(
            name="coverage-v0",
            num_agents=self.n,
            obs_sizes=(obs_size,) * self.n,
            action_spaces=(Discrete(NUM_ACTIONS),) * self.n,
            agent_types=(0,) * self.n,
            episode_limit=self.max_steps,
            shared_reward=False,
            state_dim=2 * hw + 6 * self.n,
        )

    def _walls(self, key: jax.Array) -> jax.Array:
        if self.map_pool:
            # Map i of the pool is drawn from fold_in(PRNGKey(map_seed), i): the training pool is
            # i < map_pool, the held-out maps map_pool <= i < 2 map_pool (never seen in training).
            index = jax.random.randint(key, (), 0, self.map_pool) + self.map_pool * self.heldout_maps
            key = jax.random.fold_in(jax.random.PRNGKey(self.map_seed), index)
        return coverage_maps.random_walls(key, (self.height, self.width), self.num_walls, self.n)

    def reset(self, key: jax.Array) -> tuple[jax.Array, CoverageState]:
        map_key, start_key = jax.random.split(key)
        walls = self._walls(map_key) if self.random_map else jnp.asarray(self.fixed_walls)
        if self.random_map or self.random_start:
            pos, heading = coverage_maps.place_agents(start_key, walls, self.n)
        else:
            pos, heading = jnp.asarray(self.fixed_pos), jnp.asarray(self.fixed_heading)
        state = self.init_state(walls, pos, heading)
        return self.observe(state), state

    def init_state(self, walls: jax.Array, pos: jax.Array, heading: jax.Array) -> CoverageState:
        """The episode start with ``walls [H, W]``, agents at ``pos [N, 2]`` facing ``heading [N]``.

        Start tiles are covered and each agent has seen its first view. The
        caller keeps agents on distinct free tiles and every free tile reachable.
        """
        walls, pos = jnp.asarray(walls, jnp.bool_), jnp.asarray(pos, jnp.int32)
        covered = jnp.zeros_like(walls).at[pos[:, 0], pos[:, 1]].set(True)
        memory = jnp.full((self.n, self.height, self.width), UNKNOWN, jnp.int8)
        zero = jnp.zeros((), jnp.int32)
        heading = jnp.asarray(heading, jnp.int32)
        state = CoverageState(
            step=zero, walls=walls, covered=covered, pos=pos, heading=heading, memory=memory
        )
        return state.replace(memory=self._remember(state))

    def _visible(self, pos: jax.Array, heading: jax.Array) -> jax.Array:
        """``[N, H, W]`` bool: the tiles in each agent's view cone."""
        cells = pos[:, None, :] + rotate(jnp.asarray(self.view_offsets)[None], heading[:, None])  # [N, K, 2]
        agent = jnp.broadcast_to(jnp.arange(self.n)[:, None], cells.shape[:2])
        vis = jnp.zeros((self.n, self.height, self.width), jnp.bool_)
        # Cells off the grid fall outside the array and are dropped.
        rows = jnp.where(cells[..., 0] < 0, self.height, cells[..., 0])
        cols = jnp.where(cells[..., 1] < 0, self.width, cells[..., 1])
        return vis.at[agent, rows, cols].set(True, mode="drop")

    def _remember(self, state: CoverageState) -> jax.Array:
        """``[N, H, W]`` int8 memory after the agents look at their cones."""
        vis = self._visible(state.pos, state.heading)
        now = jnp.where(state.walls, WALL, jnp.where(state.covered, COVERED, SEEN)).astype(jnp.int8)
        if self.shared_map:
            vis = jnp.broadcast_to(jnp.any(vis, axis=0), vis.shape)
        return jnp.where(vis, now[None], state.memory)

    def step(self, key: jax.Array, state: CoverageState, actions: jax.Array):
        actions = jnp.asarray(actions, jnp.int32)
        forward = actions == FORWARD
        target = state.pos + jnp.asarray(DIRS)[state.heading]
        inside = jnp.all((target >= 0) & (target < jnp.array([self.height, self.width])), axis=-1)
        clipped = jnp.clip(target, 0, jnp.array([self.height - 1, self.width - 1]))
        hits_wall = forward & (~inside | state.walls[clipped[:, 0], clipped[:, 1]])
        wants = forward & ~hits_wall
        pos = _resolve(state.pos, jnp.where(wants[:, None], target, state.pos))
        moved = jnp.any(pos != state.pos, axis=-1)
        hits_agent = wants & ~moved
        was_covered = state.covered[pos[:, 0], pos[:, 1]]
        covered = state.covered.at[pos[:, 0], pos[:, 1]].set(True)

        turn = jnp.where(actions == TURN_LEFT, -1, jnp.where(actions == TURN_RIGHT, 1, 0))
        heading = (state.heading + turn) % 4
        done_before = jnp.all(state.covered | state.walls)
        terminated = jnp.all(covered | state.walls)
        completed = terminated & ~done_before

        new_r, revisit_r, agent_r, wall_r = self.rewards
        reward = (
            new_r * (moved & ~was_covered)
            + revisit_r * (moved & was_covered)
            + agent_r * hits_agent
            + wall_r * hits_wall
            + self.completion_reward * completed
            + self.step_reward
        ).astype(jnp.float32)

        new = state.replace(step=state.step + 1, covered=covered, pos=pos, heading=heading)
        new = new.replace(memory=self._remember(new))
        truncated = (new.step >= self.max_steps) & ~terminated
        free = jnp.maximum(jnp.sum(~state.walls), 1)
        info = {
            "coverage": (jnp.sum(covered & ~state.walls) / free).astype(jnp.float32),
            "agent_collisions": jnp.sum(hits_agent).astype(jnp.int32),
            "wall_collisions": jnp.sum(hits_wall).astype(jnp.int32),
            "success": terminated,
            "steps_to_cover": steps_to_cover_term(new.step, done_before),
        }
        return self.observe(new), new, reward, terminated, truncated, info

    def tile_codes(self, state: CoverageState) -> jax.Array:
        """``[N, H, W]`` int32 each agent's map of codes with itself and the agents in view drawn in."""
        vis = self._visible(state.pos, state.heading)
        codes = state.memory.astype(jnp.int32)
        rows, cols = state.pos[:, 0], state.pos[:, 1]
        seen = vis[:, rows, cols]  # [N observer, N other]
        rel = jnp.asarray(REL_CODES)[(state.heading[None, :] - state.heading[:, None]) % 4]
        observer = jnp.arange(self.n)[:, None]
        value = jnp.where(seen, rel, codes[:, rows, cols])
        value = jnp.where(observer == jnp.arange(self.n)[None, :], SELF, value)
        observer = jnp.broadcast_to(observer, value.shape)
        return codes.at[observer, rows[None, :], cols[None, :]].set(value)

    def observe(self, state: CoverageState) -> jax.Array:
        codes = self.tile_codes(state)
        if self.observation == "cone":
            heading = jax.nn.one_hot(state.heading, 4, dtype=jnp.float32)
            return jnp.concatenate([codes.reshape(self.n, -1).astype(jnp.float32), heading], axis=-1)
        world = state.pos[:, None, :] + rotate(jnp.asarray(self.crop_offsets)[None], state.heading[:, None])
        inside = jnp.all((world >= 0) & (world < jnp.array([self.height, self.width])), axis=-1)
        rows = jnp.clip(world[..., 0], 0, self.height - 1)
        cols = jnp.clip(world[..., 1], 0, self.width - 1)
        tokens = codes[jnp.arange(self.n)[:, None], rows, cols]  # [N, C*C]
        return jnp.where(inside, tokens, OUTSIDE).astype(jnp.float32)

    def global_state(self, state: CoverageState) -> jax.Array:
        scale = jnp.array([self.height, self.width], jnp.float32)
        agents = jnp.concatenate(
            [state.pos / scale, jax.nn.one_hot(state.heading, 4, dtype=jnp.float32)], axis=-1
        )
        return jnp.concatenate(
            [state.walls.reshape(-1), state.covered.reshape(-1), agents.reshape(-1)]
        ).astype(jnp.float32)

    def entities(self, state: CoverageState) -> Entities:
        """The ``N`` agents (kind 0) at ``(row, col)``; feature: heading one-hot ``[N, 4]``.
        Tiles are a grid, not entities: networks read them from the observation."""
        n = self.spec.num_agents
        return Entities.build(state.pos, [0] * n, feat=jax.nn.one_hot(state.heading, 4))

    def render_trajectory(self, states, ax, by_agent: bool = False) -> None:
        """Draw one episode (``states``: its per-step states, reset first) on ``ax``: walls, the
        tiles covered during it shaded (``by_agent``: tinted by the agent that covered each first),
        each agent's path through cell centres in its colour and its start marked
        (:func:`marlax.envs.grid.coverage_render.draw_trajectory`)."""
        from marlax.envs.grid.coverage_render import draw_trajectory

        draw_trajectory(states, ax, by_agent=by_agent)

    def render(self, state: CoverageState, ax) -> None:
        from matplotlib.patches import Rectangle

        walls, covered = np.asarray(state.walls), np.asarray(state.covered)
        image = np.ones((self.height, self.width, 3))
        image[covered] = (0.70, 0.90, 0.70)
        image[walls] = (0.0, 0.0, 0.0)
        ax.imshow(image, origin="upper", extent=(-0.5, self.width - 0.5, self.height - 0.5, -0.5))
        vis = np.asarray(self._visible(state.pos, state.heading))
        colours = [f"C{i % 10}" for i in range(self.n)]
        markers = ["^", ">", "v", "<"]
        for i, ((r, c), h) in enumerate(zip(np.asarray(state.pos), np.asarray(state.heading), strict=True)):
            for vr, vc in zip(*np.nonzero(vis[i]), strict=True):
                ax.add_patch(Rectangle((vc - 0.5, vr - 0.5), 1, 1, color=colours[i], alpha=0.15, lw=0))
            ax.plot(c, r, marker=markers[int(h)], color=colours[i], markersize=14, ls="none")
        ax.set_xticks(np.arange(-0.5, self.width, 1), minor=True)
        ax.set_yticks(np.arange(-0.5, self.height, 1), minor=True)
        ax.grid(which="minor", color="0.6", lw=0.5)
        ax.tick_params(which="both", bottom=False, left=False, labelbottom=False, labelleft=False)
        share = covered[~walls].mean() if (~walls).any() else 1.0
        ax.set_title(f"step {int(state.step)}  coverage {share:.0%}")


def steps_to_cover_term(step: jax.Array, done_before: jax.Array) -> jax.Array:
    """``[]`` float32 per-step term of ``info["steps_to_cover"]``: ``2 t - 1`` after step ``t``
    (``step`` counts the steps taken, this one included), 0 once the map was covered before it.

    Evaluation reports an info scalar as its mean over the episode's ``T`` steps
    (:func:`marlax.experiment.evaluate.episodes`), and ``sum_{t=1..T} (2 t - 1) / T = T``: the
    mean is the episode's length. Covering the last free tile ends the episode, so that length is
    the steps to full coverage, and the episode limit (``max_steps``, or a shorter time limit) when
    the map was never covered (read it beside ``success``). A map covered at reset gives 0. The
    paper reports steps to full coverage without saying what an uncovered map counts; the limit
    keeps every episode's number finite, so seeds average.
    """
    return jnp.where(done_before, 0, 2 * step - 1).astype(jnp.float32)


def _resolve(pos: jax.Array, target: jax.Array) -> jax.Array:
    """``[N, 2]`` positions after simultaneous moves from ``pos`` towards ``target``.

    An agent whose move would share a cell with another agent, or swap cells
    with one, stays put; repeating ``N`` times settles every chain of failures.
    """
    n = pos.shape[0]
    others = ~jnp.eye(n, dtype=jnp.bool_)

    def body(_, final):
        moving = jnp.any(final != pos, axis=-1)
        shared = jnp.all(final[:, None] == final[None, :], axis=-1) & others
        swapped = (
            jnp.all(final[:, None] == pos[None, :], axis=-1)
            & jnp.all(final[None, :] == pos[:, None], axis=-1)
            & others
        )
        back = moving & jnp.any(shared | swapped, axis=-1)
        return jnp.where(back[:, None], pos, final)

    return jax.lax.fori_loop(0, n, body, target)
