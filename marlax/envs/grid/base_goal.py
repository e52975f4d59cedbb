"""Two-robot base/goal coordination: both robots reach a different target without colliding.

The benchmark of "simulation based learning for a multi-agent system acting in
a physical environment" (MAAC robots), in two versions sharing one core:

* :class:`BaseGoal` (``base_goal-v0``): the paper's 30 x 30 grid simulation.
* :class:`BaseGoalContinuous` (``base_goal_continuous-v0``): the 400 x 400 pixel
  model of the laboratory arena, with outbound and return tasks.

Positions are ``(x, y)`` with ``y`` growing upwards ("up" adds to ``y``).

Options no episode could use are refused when the world is built (a
:class:`~marlax.errors.MarlaxError`): robots that would start closer than the
collision radius, targets so close that robots within the success radius of
each would collide, moves longer than the arena.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from marlax.envs.core import Discrete, Entities, EnvSpec, EnvState, MultiAgentEnv
from marlax.envs.grid import base_goal_features
from marlax.errors import MarlaxError

UP, DOWN, LEFT, RIGHT = 0, 1, 2, 3
# Unit moves of headings 0..7: up, down, left, right, then the diagonals.
HEADINGS = np.array(
    [[0, 1], [0, -1], [-1, 0], [1, 0], [-1, 1], [1, 1], [-1, -1], [1, -1]], np.float32
) / np.array([[1], [1], [1], [1], [np.sqrt(2)], [np.sqrt(2)], [np.sqrt(2)], [np.sqrt(2)]], np.float32)
OBSERVATIONS = base_goal_features.OBSERVATIONS
TASKS = ("outbound", "return")


@struct.dataclass
class BaseGoalState(EnvState):
    """Base/goal state.

    Attributes:
        step: ``[]`` int32 steps taken in the episode.
        pos: ``[2, 2]`` float32 ``(x, y)`` of each robot (whole numbers on the grid).
    """

    pos: jax.Array


class _BaseGoalCore(MultiAgentEnv):
    """Rules shared by the grid and the pixel arena (see the subclasses)."""

    def _setup(
        self,
        name: str,
        size: float,
        lowest: float,
        highest: float,
        bases,
        goals,
        task: str,
        moves: np.ndarray,
        collision_radius: float,
        success_radius: float,
        collision_reward: float,
        success_reward: float,
        step_reward: float,
        observation: str,
        normalize: bool,
        self_first: bool,
        max_steps: int,
        start_noise: float = 0.0,
        move_noise: float = 0.0,
        swept: bool = False,
        progress_reward: float = 0.0,
        own_targets: bool = False,
        goal_option: str = "goals",
        success_option: str = "success_radius",
    ) -> None:
        tag = name.split("-")[0]
        if task not in TASKS:
            raise MarlaxError(f"{tag}: task {task!r} is not one of {', '.join(TASKS)}")
        if observation not in OBSERVATIONS:
            raise MarlaxError(f"{tag}: observation {observation!r} is not one of {', '.join(OBSERVATIONS)}")
        for what, points in (("bases", bases), (goal_option, goals)):
            pts = np.asarray(points, np.float32)
            if pts.shape != (2, 2):
                raise MarlaxError(f"{tag}: {what} must be two (x, y) pairs, got {points!r}")
            if np.any(pts < lowest) or np.any(pts > highest):
                raise MarlaxError(f"{tag}: {what} {points!r} must lie in [{lowest:g}, {highest:g}]")
        if max_steps < 1:
            raise MarlaxError(f"{tag}: max_steps must be at least 1, got {max_steps}")
        if success_radius <= 0 or collision_radius <= 0:
            raise MarlaxError(
                f"{tag}: {success_option} and collision_radius must be positive, got {success_radius:g}, "
                f"{collision_radius:g}"
            )
        if start_noise < 0 or move_noise < 0:
            raise MarlaxError(
                f"{tag}: start_noise and move_noise must be at least 0, got {start_noise:g}, {move_noise:g}"
            )
        bases_a, goals_a = np.asarray(bases, np.float32), np.asarray(goals, np.float32)
        self.start, self.targets = (bases_a, goals_a) if task == "outbound" else (goals_a, bases_a)
        starts, ends = ("bases", goal_option) if task == "outbound" else (goal_option, "bases")
        apart = float(np.linalg.norm(self.start[0] - self.start[1]))
        if apart < collision_radius:
            raise MarlaxError(
                f"{tag}: the {task} task starts the robots on the {starts}, {apart:g} apart: closer than "
                f"the collision radius {collision_radius:g}, so they start collided; move them apart"
            )
        # Robots within success_radius of targets D apart are at most D + 2 * success_radius apart.
        reach = float(np.linalg.norm(self.targets[0] - self.targets[1])) + 2 * success_radius
        if reach <= collision_radius:
            raise MarlaxError(
                f"{tag}: the {task} task's targets (the {ends}) cannot both be reached without a "
                f"collision: robots within {success_option} {success_radius:g} of each are less than "
                f"{reach:g} apart, inside the collision radius {collision_radius:g}; move them apart or "
                f"raise {success_option}"
            )
        self.bases, self.goals, self.task = bases_a, goals_a, task
        self.size, self.lowest, self.highest = float(size), float(lowest), float(highest)
        self.moves = np.asarray(moves, np.float32)  # [A, 2]
        self.collision_radius, self.success_radius = float(collision_radius), float(success_radius)
        self.collision_reward, self.success_reward = float(collision_reward), float(success_reward)
        self.step_reward = float(step_reward)
        self.observation, self.normalize, self.self_first = observation, bool(normalize), bool(self_first)
        self.max_steps = int(max_steps)
        self.start_noise, self.move_noise = float(start_noise), float(move_noise)
        self.swept = bool(swept)
        if progress_reward < 0:
            raise MarlaxError(f"{tag}: progress_reward must be at least 0, got {progress_reward:g}")
        self.progress_reward = float(progress_reward)
        self.own_targets = bool(own_targets)
        feature_size = base_goal_features.SIZES[observation]
        self.spec = EnvSpec(
            name=name,
            num_agents=2,
            obs_sizes=(feature_size, feature_size),
            action_spaces=(Discrete(len(self.moves)),) * 2,
            agent_types=(0, 0),
            episode_limit=self.max_steps,
            shared_reward=True,
            state_dim=feature_size,
        )

    def reset(self, key: jax.Array) -> tuple[jax.Array, BaseGoalState]:
        pos = jnp.asarray(self.start)
        if self.start_noise > 0:
            pos = pos + jax.random.uniform(key, (2, 2), minval=-self.start_noise, maxval=self.start_noise)
            pos = jnp.clip(pos, self.lowest, self.highest)
        state = BaseGoalState(step=jnp.zeros((), jnp.int32), pos=pos)
        return self.observe(state), state

    def step(self, key: jax.Array, state: BaseGoalState, actions: jax.Array):
        move = jnp.asarray(self.moves)[jnp.asarray(actions, jnp.int32)]  # [2, 2]
        if self.move_noise > 0:
            move = move + self.move_noise * jax.random.normal(key, (2, 2))
        proposed = state.pos + move
        # A move that would leave the area leaves that robot where it was.
        inside = jnp.all((proposed >= self.lowest) & (proposed <= self.highest), axis=-1)
        pos = jnp.where(inside[:, None], proposed, state.pos)
        new = BaseGoalState(step=state.step + 1, pos=pos)

        collision = _closest_approach(state.pos, pos, self.swept) < self.collision_radius
        near = self.target_distances(new) < self.success_radius  # [agent, target]
        swapped = jnp.asarray(False) if self.own_targets else near[0, 1] & near[1, 0]
        success = ((near[0, 0] & near[1, 1]) | swapped) & ~collision
        terminated = collision | success
        team = jnp.where(success, self.success_reward, self.step_reward)
        if self.progress_reward > 0:
            # Potential-based shaping (Ng, Harada and Russell, 1999) with the potential minus the
            # robots' summed distance to the targets under the better pairing (px): the step's
            # progress towards where success is judged.
            team = team + self.progress_reward * (self.target_cost(state) - self.target_cost(new))
        team = jnp.where(collision, self.collision_reward, team)
        reward = jnp.full((2,), team, jnp.float32)
        truncated = (new.step >= self.max_steps) & ~terminated
        info = {
            "collision": collision,
            "success": success,
            "agent_distance": jnp.linalg.norm(pos[0] - pos[1]).astype(jnp.float32),
        }
        return self.observe(new), new, reward, terminated, truncated, info

    def target_cost(self, state: BaseGoalState) -> jax.Array:
        """``[]`` the robots' summed distance to the targets under the pairing success is judged by:
        robot ``i`` to target ``i`` with ``own_targets``, else the better of the two pairings."""
        d = self.target_distances(state)
        own = d[0, 0] + d[1, 1]
        return own if self.own_targets else jnp.minimum(own, d[0, 1] + d[1, 0])

    def target_distances(self, state: BaseGoalState) -> jax.Array:
        """``[2, 2]`` Euclidean distance from robot ``i`` to target ``j``."""
        return jnp.linalg.norm(state.pos[:, None, :] - jnp.asarray(self.targets)[None], axis=-1)

    def features(self, state: BaseGoalState) -> jax.Array:
        """``[2, F]`` each robot's features with robot ``i`` as the paper's "1st agent" (self first)."""
        return base_goal_features.features(
            state.pos, jnp.asarray(self.targets), self.observation, self.normalize, self.size, xp=jnp
        )

    def observe(self, state: BaseGoalState) -> jax.Array:
        return base_goal_features.observe(
            state.pos,
            jnp.asarray(self.targets),
            self.observation,
            self.normalize,
            self.self_first,
            self.size,
            xp=jnp,
        )

    def global_state(self, state: BaseGoalState) -> jax.Array:
        """``[F]`` the features in the paper's order (robot 0 as the 1st agent)."""
        return self.features(state)[0]

    def entities(self, state: BaseGoalState) -> Entities:
        """Four entities at ``(x, y)``: the two robots (kind 0), then the current task's two
        targets (kind 1; target ``i`` is robot ``i``'s)."""
        pos = jnp.concatenate([state.pos, jnp.asarray(self.targets)])
        return Entities.build(pos, [0, 0, 1, 1])

    def render(self, state: BaseGoalState, ax) -> None:
        from matplotlib.patches import Circle

        ax.set_xlim(self.lowest - 0.5 * self.collision_radius, self.highest + 0.5 * self.collision_radius)
        ax.set_ylim(self.lowest - 0.5 * self.collision_radius, self.highest + 0.5 * self.collision_radius)
        ax.set_aspect("equal")
        for x, y in self.bases:
            ax.plot(x, y, marker="s", color="0.4", markersize=10, ls="none")
        for x, y in self.goals:
            ax.plot(x, y, marker="*", color="goldenrod", markersize=14, ls="none")
        for x, y in self.targets:
            ax.add_patch(Circle((x, y), self.success_radius, fill=False, ls="--", color="goldenrod"))
        for i, (x, y) in enumerate(np.asarray(state.pos)):
            ax.add_patch(Circle((x, y), 0.5 * self.collision_radius, color=f"C{i}", alpha=0.8))
        ax.set_title(f"{self.task}  step {int(state.step)}")


def _closest_approach(before: jax.Array, after: jax.Array, swept: bool) -> jax.Array:
    """``[]`` the robots' distance after the step, or (``swept``) the least distance while moving.

    Both robots move in straight lines at constant speed during the step, so
    their separation is ``r0 + t * dr`` for ``t`` in ``[0, 1]``.
    """
    r1 = after[0] - after[1]
    if not swept:
        return jnp.linalg.norm(r1)
    r0 = before[0] - before[1]
    dr = r1 - r0
    t = jnp.clip(-jnp.dot(r0, dr) / jnp.maximum(jnp.dot(dr, dr), 1e-12), 0.0, 1.0)
    return jnp.linalg.norm(r0 + t * dr)


class BaseGoal(_BaseGoalCore):
    """Grid version: two robots on a ``size x size`` grid move from their bases to the goals.

    Cells are ``(x, y)`` with coordinates ``0..size-1``; robot ``i`` starts on
    base ``i`` (``task="return"``: on goal ``i``, heading for the bases).
    Actions ``[2]`` int32: 0 up (+y), 1 down, 2 left (-x), 3 right; a move off
    the grid leaves the robot in place.

    Team reward (both robots get it), as in the paper: -100 and termination
    when both robots are on one cell (robots that swap cells pass each
    other); ``success_reward`` (+10) and termination when each target has its
    own robot closer than ``goal_radius`` (2: the target cell or one of its 8
    neighbours, the paper's "close proximity of less than two"); -1 otherwise.
    ``max_steps`` truncates.

    Observation ``[2, F]`` float32, for the linear methods of the paper, each
    robot seeing itself as the "1st agent" (``self_first=False``: both see the
    paper's order, robot 0 first); divided by ``size`` when ``normalize``:

    * ``"position"`` ``F = 4``: own ``(x, y)``, then the other robot's.
    * ``"table1"`` ``F = 10``: Table 1, ``(target - robot)`` as (horizontal,
      vertical) for robot (self, other) x target (1st, 2nd), then
      ``other - self``.
    * ``"critic"`` ``F = 3``: the critic's Euclidean distances, self to its own
      target (target ``i`` for robot ``i``), other to its own target, self to other.

    ``global_state`` ``[F]`` is the same features in the paper's order (robot 0
    first): Table 1's ``Phi(s)`` for centralised Q-learning, the critic's
    ``phi~(s)``. ``info``: ``collision``, ``success`` (bool), ``agent_distance``.
    Both robots are of one type (``agent_types (0, 0)``): identical machines
    and either may take either target; only their starts tell them apart.
    """

    def __init__(
        self,
        size: int = 30,
        bases: tuple[tuple[int, ...], ...] = ((7, 7), (7, 21)),
        goals: tuple[tuple[int, ...], ...] = ((14, 14), (21, 14)),
        task: str = "outbound",
        goal_radius: float = 2.0,
        collision_reward: float = -100.0,
        success_reward: float = 10.0,
        step_reward: float = -1.0,
        observation: str = "table1",
        normalize: bool = True,
        self_first: bool = True,
        max_steps: int = 100,
    ):
        """Build the grid.

        Args:
            size: side of the square grid in cells, at least 2; cell coordinates run 0..size-1.
            bases: two (x, y) cells, base i being robot i's start (outbound) or target (return).
            goals: two (x, y) cells, goal i being robot i's target (outbound) or start (return).
            task: "outbound" (start on the bases, reach the goals) or "return" (goals to the bases).
            goal_radius: success: each target has its own robot closer than this, in cells (positive).
            collision_reward: team reward when both robots land on one cell, which ends the episode.
            success_reward: team reward when each target has its own robot, which ends the episode.
            step_reward: team reward of a step that ends in neither a collision nor success.
            observation: features each robot sees: "position" (4), "table1" (10) or "critic" (3).
            normalize: divide the features (in cells) by size.
            self_first: each robot sees itself as the 1st agent; False: both see robot 0 first.
            max_steps: truncate after this many steps, at least 1.
        """
        if size < 2:
            raise MarlaxError(f"base_goal: size must be at least 2, got {size}")
        self._setup(
            "base_goal-v0",
            float(size),
            0.0,
            float(size - 1),
            bases,
            goals,
            task,
            HEADINGS[:4],
            collision_radius=1.0,
            success_radius=goal_radius,
            collision_reward=collision_reward,
            success_reward=success_reward,
            step_reward=step_reward,
            observation=observation,
            normalize=normalize,
            self_first=self_first,
            max_steps=max_steps,
            success_option="goal_radius",
        )


class BaseGoalContinuous(_BaseGoalCore):
    """Pixel version: the 400 x 400 px model of the laboratory arena (1 m a side).

    Robot ``i`` starts at base ``i`` and the targets are the landmarks
    (``task="outbound"``), or starts at landmark ``i`` and returns to the bases
    (``task="return"``). Positions are real ``(x, y)`` in ``[0, size]``.

    Actions ``[2]`` int32, discrete as in the paper's linear methods: action
    ``a`` moves ``speeds[a // num_headings]`` px along heading
    ``a % num_headings`` (0 up, 1 down, 2 left, 3 right, and with 8 headings
    4-7 the diagonals up-left, up-right, down-left, down-right); the default
    is the paper's four moves of 10 px. ``move_noise`` adds Gaussian noise
    (px) to each move and ``start_noise`` a uniform jitter (px) to the starts,
    for robustness before running on robots. A move that would leave the
    arena leaves the robot in place.

    Team reward: ``collision_reward`` (-1000) and termination when the robots
    come closer than ``collision_radius`` (10 px) at any moment of the step,
    both moving in straight lines (``swept_collision=False``: only where the
    step ends, so robots may pass through each other); ``success_reward`` (+100) and
    termination when each target has its own robot closer than
    ``success_radius`` (5 px); ``step_reward`` (-1, as on the grid) otherwise.

    Observations, ``global_state``, ``info`` and agent types are those of
    :class:`BaseGoal`.
    """

    def __init__(
        self,
        size: float = 400.0,
        bases: tuple[tuple[float, ...], ...] = ((100.0, 100.0), (100.0, 300.0)),
        landmarks: tuple[tuple[float, ...], ...] = ((200.0, 200.0), (300.0, 200.0)),
        task: str = "outbound",
        num_headings: int = 4,
        speeds: tuple[float, ...] = (10.0,),
        collision_radius: float = 10.0,
        success_radius: float = 5.0,
        collision_reward: float = -1000.0,
        success_reward: float = 100.0,
        step_reward: float = -1.0,
        start_noise: float = 0.0,
        move_noise: float = 0.0,
        swept_collision: bool = True,
        progress_reward: float = 0.0,
        own_targets: bool = False,
        observation: str = "table1",
        normalize: bool = True,
        self_first: bool = True,
        max_steps: int = 200,
    ):
        """Build the arena.

        Args:
            size: side of the square arena in px, positive; positions lie in [0, size].
            bases: two (x, y) in px, base i is robot i's start (outbound) or target (return).
            landmarks: two (x, y) in px, landmark i is robot i's target (outbound) or start (return).
            task: "outbound" (start on the bases, reach the landmarks) or "return" (landmarks to bases).
            num_headings: 4 (up, down, left, right) or 8 (and the diagonals) directions of a move.
            speeds: move lengths in px, each in (0, size]; num_headings actions per speed.
            collision_radius: robots closer than this, in px (positive), collide and end the episode.
            success_radius: success: each target has its own robot closer than this, in px (positive).
            collision_reward: team reward of a collision, which ends the episode.
            success_reward: team reward when each target has its own robot, which ends the episode.
            step_reward: team reward of a step that ends in neither a collision nor success.
            start_noise: half-width in px of a uniform jitter added to each start coordinate, at least 0.
            move_noise: standard deviation in px of Gaussian noise added to each move coordinate, at least 0.
            swept_collision: check the robots' closest approach during the step; False: only where it ends.
            progress_reward: reward per px the robots' summed distance to the targets shrinks in a step
                (potential-based shaping; 0, the paper's sparse reward, turns it off).
            own_targets: success needs robot i at target i (the targets a broker assigns), not either
                pairing of robots and targets.
            observation: features each robot sees: "position" (4), "table1" (10) or "critic" (3).
            normalize: divide the features (in px) by size.
            self_first: each robot sees itself as the 1st agent; False: both see robot 0 first.
            max_steps: truncate after this many steps, at least 1.
        """
        if size <= 0:
            raise MarlaxError(f"base_goal_continuous: size must be positive, got {size}")
        if num_headings not in (4, 8):
            raise MarlaxError(f"base_goal_continuous: num_headings must be 4 or 8, got {num_headings}")
        if not speeds or any(not 0 < s <= size for s in speeds):
            raise MarlaxError(
                f"base_goal_continuous: speeds must be positive and at most size {size:g} (a longer move "
                f"always leaves the arena), got {speeds!r}"
            )
        moves = np.concatenate([s * HEADINGS[:num_headings] for s in speeds])
        self._setup(
            "base_goal_continuous-v0",
            float(size),
            0.0,
            float(size),
            bases,
            landmarks,
            task,
            moves,
            collision_radius=collision_radius,
            success_radius=success_radius,
            collision_reward=collision_reward,
            success_reward=success_reward,
            step_reward=step_reward,
            observation=observation,
            normalize=normalize,
            self_first=self_first,
            max_steps=max_steps,
            start_noise=start_noise,
            move_noise=move_noise,
            swept=swept_collision,
            progress_reward=progress_reward,
            own_targets=own_targets,
            goal_option="landmarks",
        )
