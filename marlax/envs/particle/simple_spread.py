"""Cooperative navigation (MPE ``simple_spread_v3`` / ``simple_spread_v4``): N agents cover N landmarks."""

from __future__ import annotations

from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np

from marlax.envs.core import Box, Discrete, Entities, EnvSpec
from marlax.envs.particle import physics
from marlax.envs.particle.physics import ParticleState
from marlax.envs.particle.render import AGENT_BLUE, LANDMARK_GREY, draw_particles
from marlax.envs.particle.visibility import KnnMode, views
from marlax.envs.particle.world import ParticleWorld
from marlax.errors import MarlaxError

AGENT_SIZE = 0.15
LANDMARK_SIZE = 0.05
OCCUPIED_RADIUS = 0.1


class SimpleSpread(ParticleWorld):
    """N agents and N landmarks; agents spread out to cover every landmark without colliding.

    Rules, rewards and observations are those of mpe2's ``simple_spread_v3``
    (``version=3``, the id ``simple_spread-v3``) and ``simple_spread_v4``
    (``version=4``, ``simple_spread-v4``, mpe2 1.2.0). The versions differ in
    one rule only: with ``terminate_on_success``, a step that succeeds at
    ``max_cycles`` is truncated in v3 (the time limit came first) and
    terminated in v4 (success is tested first). Curriculum is not modelled.

    State (:class:`~marlax.envs.particle.physics.ParticleState`), with ``E = 2N``:
        step ``[]`` int32; pos ``[E, 2]`` float32 (agents ``0..N-1``, then
        landmarks); vel ``[E, 2]`` float32.

    Observation ``[N, 4 + 2 K_l + 4 K_a]`` float32, per agent ``i``, in this order:
        own velocity ``[2]``; own position ``[2]``; landmark positions relative
        to ``i`` ``[K_l, 2]``; other agents' positions relative to ``i``
        ``[K_a, 2]``; communication of those agents ``[K_a, 2]`` (always zero:
        agents are silent). With full observability (the default) ``K_l = N``
        and ``K_a = N - 1`` in entity order (``i`` skipped), i.e. ``[N, 6N]``.

    Partial observability (mpe2 1.2.0's options, any version; see
    :mod:`marlax.envs.particle.visibility`): ``radius`` hides entities farther
    than it, ``num_landmark_neighbors`` / ``num_agent_neighbors`` keep only
    that many nearest landmarks / other agents; ``knn_mode="compact"`` lists
    the seen ones nearest first in ``K`` slots (the cap, or the group size
    for a radius alone), ``"masked"`` keeps full observability's slots and
    zeros the unseen. Communication slots follow the agent slots.

    Actions: ``[N]`` int32 in ``0..4`` (no-op, left, right, down, up), or with
    ``continuous_actions`` ``[N, 5]`` float32 clipped to ``[0, 1]`` where the
    force is ``(a[2] - a[1], a[4] - a[3]) * 5``.

    Reward ``[N]``: ``(1 - local_ratio) * global + local_ratio * local_i`` with
    ``global = -sum_l min_i |p_i - l|`` and ``local_i = -(number of other
    agents j with |p_i - p_j| < 0.3)``, from the positions after the move.

    Episodes are truncated once ``step >= max_cycles``. With
    ``terminate_on_success`` they terminate when every landmark has an agent
    closer than 0.1 (after the move), the last cycle as ``version`` says;
    otherwise they never terminate.

    ``global_state`` is the concatenation of all observations ``[D * N]``
    (what mpe2's ``state()`` returns). ``info`` holds ``collisions`` (colliding
    agent pairs), ``occupied_landmarks`` (landmarks within 0.1 of an agent) and
    ``min_dist_sum`` (``-global``), all float32 scalars.

    ``entities`` kinds: 0 agent, 1 landmark.
    """

    # How evaluation reduces each info metric over an episode (envs.core.METRIC_KINDS).
    metric_kinds = {"collisions": "total", "occupied_landmarks": "mean", "min_dist_sum": "mean"}
    goal_tolerance = OCCUPIED_RADIUS  # curricula: a mean landmark distance under 0.1 reached the goal
    demo_script = "cover"  # envs.scripted: each agent heads for a landmark of its own

    def __init__(
        self,
        num_agents: int = 3,
        local_ratio: float = 0.5,
        max_cycles: int = 25,
        continuous_actions: bool = False,
        terminate_on_success: bool = False,
        num_agent_neighbors: int | None = None,
        num_landmark_neighbors: int | None = None,
        radius: float | None = None,
        knn_mode: KnnMode = "compact",
        version: Literal[3, 4] = 3,
    ):
        """Build the world.

        Args:
            num_agents: N, the agents and the landmarks (N of each), at least 1.
            local_ratio: weight in [0, 1] of each agent's own collision penalty; the rest is the team's.
            max_cycles: truncate after this many steps, at least 1 (mpe2's 25).
            continuous_actions: ``[N, 5]`` float actions in [0, 1] instead of the five discrete moves.
            terminate_on_success: terminate once every landmark has an agent within 0.1; else never.
            num_agent_neighbors: see only this many nearest other agents (positive); None: all of them.
            num_landmark_neighbors: see only this many nearest landmarks (positive); None: all of them.
            radius: hide agents and landmarks farther than this distance (positive); None: no limit.
            knn_mode: slots of a filtered group: compact (seen ones nearest first) or masked (unseen zero).
            version: 3 or 4, mpe2's v3 or v4 rule for success on the last cycle (truncate or terminate).
        """
        if num_agents < 1:
            raise MarlaxError(f"simple_spread: num_agents must be at least 1, got {num_agents}")
        if not 0.0 <= local_ratio <= 1.0:
            raise MarlaxError(f"simple_spread: local_ratio must be in [0, 1], got {local_ratio}")
        if max_cycles < 1:
            raise MarlaxError(f"simple_spread: max_cycles must be at least 1, got {max_cycles}")
        if version not in (3, 4):
            raise MarlaxError(f"simple_spread: version must be 3 or 4, got {version!r}")
        self.agent_view, self.landmark_view = views(
            "simple_spread", num_agent_neighbors, num_landmark_neighbors, radius, knn_mode
        )
        n = int(num_agents)
        self.version = int(version)
        self.terminate_on_success = bool(terminate_on_success)
        self.success_over_limit = self.version >= 4
        self.n = n
        self.local_ratio = float(local_ratio)
        self.max_cycles = int(max_cycles)
        self.continuous = bool(continuous_actions)
        self.bodies = physics.Bodies.make(
            size=[AGENT_SIZE] * n + [LANDMARK_SIZE] * n,
            movable=[True] * n + [False] * n,
            collide=[True] * n + [False] * n,
        )
        self.spawn = np.ones(2 * n)
        self.agent_pairs = physics.Pairs.make([(i, j) for i in range(n) for j in range(i + 1, n)], n)
        space = Box(0.0, 1.0, (physics.CONTINUOUS_SIZE,)) if self.continuous else Discrete(physics.NUM_MOVES)
        obs_size = 4 + 2 * self.landmark_view.width(n) + 4 * self.agent_view.width(n - 1)
        self.spec = EnvSpec(
            name=f"simple_spread-v{self.version}",
            num_agents=n,
            obs_sizes=(obs_size,) * n,
            action_spaces=(space,) * n,
            agent_types=(0,) * n,
            episode_limit=self.max_cycles,
            shared_reward=False,
            state_dim=obs_size * n,
            terminates=self.terminate_on_success,
        )

    def observe(self, state: ParticleState) -> jax.Array:
        n = self.n
        px, py = state.pos[:, 0], state.pos[:, 1]  # [E]; x and y apart vectorise better
        ax, ay = px[:n], py[:n]
        lx, ly = px[n:] - ax[:, None], py[n:] - ay[:, None]  # [N, L] landmark minus agent
        ox = physics.off_diagonal(ax[None, :] - ax[:, None])  # [N, N-1] other minus agent
        oy = physics.off_diagonal(ay[None, :] - ay[:, None])
        lx, ly, _ = self.landmark_view.relative(lx, ly)  # [N, K_l]; unchanged under full observability
        ox, oy, _ = self.agent_view.relative(ox, oy)  # [N, K_a]
        k_l, k_a = lx.shape[1], ox.shape[1]
        return jnp.concatenate(
            [
                state.vel[:n],
                state.pos[:n],
                jnp.stack([lx, ly], axis=-1).reshape(n, 2 * k_l),
                jnp.stack([ox, oy], axis=-1).reshape(n, 2 * k_a),
                jnp.zeros((n, 2 * k_a), state.pos.dtype),
            ],
            axis=-1,
        )

    def _success(self, state: ParticleState) -> jax.Array:
        """Every landmark has an agent closer than 0.1 (mpe2's ``is_terminal``)."""
        n = self.n
        px, py = state.pos[:, 0], state.pos[:, 1]
        lx, ly = px[n:] - px[:n, None], py[n:] - py[:n, None]  # [N, L]
        nearest = jnp.min(jnp.sqrt(lx * lx + ly * ly), axis=0)
        return jnp.all(nearest < OCCUPIED_RADIUS)

    def distance_to_goal(self, state: ParticleState) -> jax.Array:
        """``[]`` float32: the mean over landmarks of the distance to the nearest agent
        (``min_dist_sum / N``); the goal is every landmark covered, a mean under ``goal_tolerance``."""
        n = self.n
        px, py = state.pos[:, 0], state.pos[:, 1]
        lx, ly = px[n:] - px[:n, None], py[n:] - py[:n, None]  # [N, L]
        return jnp.mean(jnp.min(jnp.sqrt(lx * lx + ly * ly), axis=0))

    def _reward(self, state: ParticleState) -> tuple[jax.Array, dict[str, jax.Array]]:
        n = self.n
        px, py = state.pos[:, 0], state.pos[:, 1]
        lx, ly = px[n:] - px[:n, None], py[n:] - py[:n, None]  # [N, L]
        nearest = jnp.min(jnp.sqrt(lx * lx + ly * ly), axis=0)  # [L] distance to the closest agent
        min_dist_sum = jnp.sum(nearest)
        dx, dy = self.agent_pairs.delta(px, py)  # [P] over unordered agent pairs
        touching = (jnp.sqrt(dx * dx + dy * dy) < 2 * AGENT_SIZE).astype(px.dtype)
        hits = self.agent_pairs.accumulate(touching, touching)  # [N] collisions of each agent
        reward = -min_dist_sum * (1.0 - self.local_ratio) - hits * self.local_ratio
        info = {
            "collisions": jnp.sum(hits) / 2.0,
            "occupied_landmarks": jnp.sum((nearest < OCCUPIED_RADIUS).astype(nearest.dtype)),
            "min_dist_sum": min_dist_sum,
        }
        return reward, info

    def entities(self, state: ParticleState) -> Entities:
        kind = jnp.asarray([0] * self.n + [1] * self.n, jnp.int32)
        return Entities.build(state.pos, kind, vel=state.vel)

    def render(self, state: ParticleState, ax) -> None:
        colors = [AGENT_BLUE] * self.n + [LANDMARK_GREY] * self.n
        draw_particles(ax, np.asarray(state.pos), self.bodies.size, colors, title=f"step {int(state.step)}")
