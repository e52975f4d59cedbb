"""Predator-prey (MPE ``simple_tag_v3`` / ``simple_tag_v4``): slow adversaries chase fast good agents."""

from __future__ import annotations

from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np

from marlax.envs.core import Box, Discrete, Entities, EnvSpec
from marlax.envs.particle import physics
from marlax.envs.particle.physics import ParticleState
from marlax.envs.particle.render import ADVERSARY_RED, GOOD_GREEN, LANDMARK_GREY, draw_particles
from marlax.envs.particle.visibility import KnnMode, views
from marlax.envs.particle.world import ParticleWorld
from marlax.errors import MarlaxError

ADVERSARY_SIZE, GOOD_SIZE, OBSTACLE_SIZE = 0.075, 0.05, 0.2
ADVERSARY_ACCEL, GOOD_ACCEL = 3.0, 4.0
ADVERSARY_MAX_SPEED, GOOD_MAX_SPEED = 1.0, 1.3
CATCH_REWARD = 10.0
CAPTURE_REWARDS = ("shared", "individual")
OBSTACLE_SPAWN = 0.9


def boundary_penalty(x: jax.Array) -> jax.Array:
    """MPE's penalty for a good agent at ``|coordinate| = x``: 0 below 0.9, then steeply up to 10."""
    return jnp.where(
        x < 0.9, 0.0, jnp.where(x < 1.0, (x - 0.9) * 10.0, jnp.minimum(jnp.exp(2.0 * x - 2.0), 10.0))
    )


class SimpleTag(ParticleWorld):
    """``A`` adversaries and ``G`` good agents among ``L`` fixed obstacles (mpe2 ``simple_tag_v3`` / ``_v4``).

    ``version=3`` (the id ``simple_tag-v3``) follows mpe2's ``simple_tag_v3``,
    ``version=4`` (``simple_tag-v4``) its ``simple_tag_v4`` (mpe2 1.2.0); they
    differ in one rule only: with ``terminate_on_success``, a step that
    succeeds at ``max_cycles`` is truncated in v3 (the time limit came first)
    and terminated in v4 (success is tested first). Curriculum is not modelled.

    Agent order is adversaries ``0..A-1`` then good agents ``A..N-1`` (``N = A + G``),
    as in mpe2. Adversaries: radius 0.075, accel 3, max speed 1.0. Good agents:
    radius 0.05, accel 4, max speed 1.3. Obstacles: radius 0.2, colliding.

    State (:class:`~marlax.envs.particle.physics.ParticleState`), with ``E = N + L``:
        step ``[]`` int32; pos ``[E, 2]`` float32 (agents, then obstacles);
        vel ``[E, 2]`` float32.

    Observation ``[N, D]`` float32 with ``D = 4 + 2L + 2(N-1) + 2G`` (an
    adversary's size) under full observability (the default); per agent
    ``i``, in this order: own velocity ``[2]``; own position ``[2]``; obstacle
    positions relative to ``i`` ``[L, 2]``; other agents' positions relative
    to ``i`` ``[N-1, 2]`` (agent order); velocities of the good agents other
    than ``i`` (``[G, 2]`` for an adversary, ``[G-1, 2]`` for a good agent).
    Good agents' rows end with two zeros of padding; ``spec.obs_sizes`` holds
    the true sizes.

    Partial observability (mpe2 1.2.0's options, any version; see
    :mod:`marlax.envs.particle.visibility`): ``radius`` hides entities farther
    than it; ``num_landmark_neighbors`` / ``num_agent_neighbors`` keep only
    that many nearest obstacles / other agents. With ``knn_mode="masked"``
    the layout above stays and unseen entities (and unseen good agents'
    velocities) are zero. With ``"compact"`` a filtered group is listed
    nearest first in ``K`` slots (the cap, or the group size for a radius
    alone); when the other agents are filtered, the velocity block has one
    pair per agent slot (the seen good agents' velocities, zero for
    adversaries and empty slots), so every agent's row has the same size.

    Actions: ``[N]`` int32 in ``0..4`` (no-op, left, right, down, up), or with
    ``continuous_actions`` ``[N, 5]`` float32 clipped to ``[0, 1]`` (mpe2's
    continuous space: force ``(a[2] - a[1], a[4] - a[3])`` times the agent's
    acceleration), or with ``force_actions`` (which implies continuous
    actions) ``[N, 2]`` float32 clipped to ``[-1, 1]``: the force ``(fx, fy)``
    itself, times the same acceleration, as the UAV tracking paper describes
    its action space. Both continuous forms give identical physics for the
    same force (``fx = a[2] - a[1]``); the paper's simplified dynamics
    (``dt = 1``, no damping) are not modelled: the MPE physics it ran on is.

    Reward ``[N]``, from positions after the move: with ``capture_reward =
    "shared"`` (mpe2) every adversary gets ``+10`` per (adversary, good
    agent) pair in contact (distance below the sum of radii), anyone's
    contact; with ``"individual"`` (the tracking paper's Eq. 3) an adversary
    gets ``+10`` per good agent it touches itself. A good agent gets ``-10``
    per adversary touching it, minus ``boundary_penalty(|x|) +
    boundary_penalty(|y|)``, either way.

    Episodes are truncated once ``step >= max_cycles``. With
    ``terminate_on_success`` they terminate when every good agent touches an
    adversary (after the move), the last cycle as ``version`` says; otherwise
    they never terminate.
    ``global_state`` concatenates the unpadded observations (mpe2's ``state()``).
    ``info`` (float32 scalars): ``catches``, the (adversary, good agent)
    contacts; ``prey_covered``, the share of good agents in contact with
    some adversary (within capture distance); ``predator_spread``, the mean
    distance over pairs of adversaries (0 with one adversary); ``clumped``,
    1 when every adversary's nearest good agent is the same one while another
    good agent is uncovered (no adversary in contact), else 0 (always 0 with
    one good agent). Averaged over an episode (as evaluation does), the last
    three are the share of time prey are covered, the mean spread and the
    share of time the team is clumped, the tracking paper's metrics; evaluation
    also reports ``clumping_rate`` (:attr:`episode_rates`): the share of
    episodes clumped in more than half of their steps (the paper counts
    clumped episodes without saying when an episode is one: our threshold).
    ``agent_types``: 0 adversary, 1 good. ``entities`` kinds: 0 adversary,
    1 good agent, 2 obstacle.
    """

    # Per-episode indicators evaluation derives from per-step info metrics (see the docstring).
    episode_rates = {"clumping_rate": ("clumped", "majority")}
    # How evaluation reduces each info metric over an episode (envs.core.METRIC_KINDS).
    metric_kinds = {"catches": "total", "prey_covered": "mean", "predator_spread": "mean", "clumped": "mean"}

    def __init__(
        self,
        num_good: int = 1,
        num_adversaries: int = 3,
        num_obstacles: int = 2,
        max_cycles: int = 25,
        continuous_actions: bool = False,
        terminate_on_success: bool = False,
        num_agent_neighbors: int | None = None,
        num_landmark_neighbors: int | None = None,
        radius: float | None = None,
        knn_mode: KnnMode = "compact",
        version: Literal[3, 4] = 3,
        force_actions: bool = False,
        capture_reward: Literal["shared", "individual"] = "shared",
    ):
        """Build the world.

        Args:
            num_good: G, the good agents (prey), at least 1.
            num_adversaries: A, the adversaries (predators), at least 1.
            num_obstacles: L, the fixed obstacles (radius 0.2), at least 0.
            max_cycles: truncate after this many steps, at least 1 (mpe2's 25).
            continuous_actions: ``[N, 5]`` float actions in [0, 1] instead of the five discrete moves.
            terminate_on_success: terminate once every good agent touches an adversary; else never.
            num_agent_neighbors: see only this many nearest other agents (positive); None: all of them.
            num_landmark_neighbors: see only this many nearest obstacles (positive); None: all of them.
            radius: hide agents and obstacles farther than this distance (positive); None: no limit.
            knn_mode: slots of a filtered group: compact (seen ones nearest first) or masked (unseen zero).
            version: 3 or 4, mpe2's v3 or v4 rule for success on the last cycle (truncate or terminate).
            force_actions: ``[N, 2]`` force actions in [-1, 1] (the UAV tracking paper's); implies continuous.
            capture_reward: shared (every adversary paid for every contact, mpe2) or individual (its own).
        """
        if num_good < 1:
            raise MarlaxError(f"simple_tag: num_good must be at least 1, got {num_good}")
        if num_adversaries < 1:
            raise MarlaxError(f"simple_tag: num_adversaries must be at least 1, got {num_adversaries}")
        if num_obstacles < 0:
            raise MarlaxError(f"simple_tag: num_obstacles must be at least 0, got {num_obstacles}")
        if max_cycles < 1:
            raise MarlaxError(f"simple_tag: max_cycles must be at least 1, got {max_cycles}")
        if version not in (3, 4):
            raise MarlaxError(f"simple_tag: version must be 3 or 4, got {version!r}")
        if capture_reward not in CAPTURE_REWARDS:
            allowed = ", ".join(CAPTURE_REWARDS)
            raise MarlaxError(f"simple_tag: capture_reward must be one of {allowed}, got {capture_reward!r}")
        self.capture_reward = capture_reward
        self.force_actions = bool(force_actions)
        self.agent_view, self.landmark_view = views(
            "simple_tag", num_agent_neighbors, num_landmark_neighbors, radius, knn_mode
        )
        self.version = int(version)
        self.terminate_on_success = bool(terminate_on_success)
        self.success_over_limit = self.version >= 4
        a, g, l_ = int(num_adversaries), int(num_good), int(num_obstacles)
        n = a + g
        self.num_adv, self.num_good, self.num_obstacles, self.n = a, g, l_, n
        self.max_cycles = int(max_cycles)
        self.continuous = bool(continuous_actions) or self.force_actions
        self.bodies = physics.Bodies.make(
            size=[ADVERSARY_SIZE] * a + [GOOD_SIZE] * g + [OBSTACLE_SIZE] * l_,
            movable=[True] * n + [False] * l_,
            collide=[True] * (n + l_),
            accel=[ADVERSARY_ACCEL] * a + [GOOD_ACCEL] * g + [physics.DEFAULT_SENSITIVITY] * l_,
            max_speed=[ADVERSARY_MAX_SPEED] * a + [GOOD_MAX_SPEED] * g + [np.inf] * l_,
        )
        # (adversary, good agent) pairs, for catches.
        self.chase_pairs = physics.Pairs.make([(i, a + j) for i in range(a) for j in range(g)], n)
        # Unordered adversary pairs, for the predator spread and predator-predator collisions.
        self.adversary_pairs = physics.Pairs.make([(i, j) for i in range(a) for j in range(i + 1, a)], a)
        self.spawn = np.asarray([1.0] * n + [OBSTACLE_SPAWN] * l_)
        k_l, k_a = self.landmark_view.width(l_), self.agent_view.width(n - 1)
        if self.agent_view.compact:  # one velocity pair per agent slot, whatever the role
            adv_vel, good_vel = k_a, k_a
        else:
            adv_vel, good_vel = g, g - 1
        base = 4 + 2 * k_l + 2 * k_a
        self.obs_sizes = (base + 2 * adv_vel,) * a + (base + 2 * good_vel,) * g
        if self.force_actions:
            space = Box(-1.0, 1.0, (2,))
        elif self.continuous:
            space = Box(0.0, 1.0, (physics.CONTINUOUS_SIZE,))
        else:
            space = Discrete(physics.NUM_MOVES)
        self.spec = EnvSpec(
            name=f"simple_tag-v{self.version}",
            num_agents=n,
            obs_sizes=self.obs_sizes,
            action_spaces=(space,) * n,
            agent_types=(0,) * a + (1,) * g,
            episode_limit=self.max_cycles,
            shared_reward=False,
            state_dim=sum(self.obs_sizes),
            terminates=self.terminate_on_success,
        )

    def observe(self, state: ParticleState) -> jax.Array:
        a, g, n = self.num_adv, self.num_good, self.n
        dtype = state.pos.dtype
        px, py = state.pos[:, 0], state.pos[:, 1]
        ax, ay = px[:n], py[:n]
        lx, ly = px[n:] - ax[:, None], py[n:] - ay[:, None]  # [N, L] obstacle minus agent
        ox = physics.off_diagonal(ax[None, :] - ax[:, None])  # [N, N-1] other minus agent
        oy = physics.off_diagonal(ay[None, :] - ay[:, None])
        lx, ly, _ = self.landmark_view.relative(lx, ly)  # [N, K_l]; unchanged under full observability
        ox, oy, (index, seen) = self.agent_view.relative(ox, oy)  # [N, K_a]
        k_l, k_a = lx.shape[1], ox.shape[1]
        common = jnp.concatenate(
            [
                state.vel[:n],
                state.pos[:n],
                jnp.stack([lx, ly], axis=-1).reshape(n, 2 * k_l),
                jnp.stack([ox, oy], axis=-1).reshape(n, 2 * k_a),
            ],
            axis=-1,
        )  # [N, 4 + 2K_l + 2K_a]
        if self.agent_view.compact:
            # Slot k holds other agent index[:, k]; only seen good agents give their velocity.
            others_vel = physics.off_diagonal(jnp.broadcast_to(state.vel[None, :n], (n, n, 2)))  # [N, N-1, 2]
            good = jnp.asarray(physics.off_diagonal(np.broadcast_to(np.arange(n) >= a, (n, n))))  # [N, N-1]
            good_seen = self.agent_view.gather(good, index, seen)
            vel = self.agent_view.gather(others_vel, index, good_seen)  # [N, K_a, 2]
            return jnp.concatenate([common, vel.reshape(n, 2 * k_a)], axis=-1)
        good_vel = state.vel[a:n]  # [G, 2]
        adv_vel = jnp.broadcast_to(good_vel.reshape(1, 2 * g), (a, 2 * g))
        others_vel = physics.off_diagonal(jnp.broadcast_to(good_vel[None], (g, g, 2))).reshape(g, 2 * (g - 1))
        good_tail = jnp.concatenate([others_vel, jnp.zeros((g, 2), dtype)], axis=-1)  # padding to D
        tail = jnp.concatenate([adv_vel, good_tail], axis=0)  # [N, 2G]
        if self.agent_view.filters:  # masked: zero the velocities of good agents not seen
            # Among the others of an adversary the good agents are columns A-1.., of a good agent A...
            seen_good = jnp.concatenate(
                [seen[:a, a - 1 :], jnp.concatenate([seen[a:, a:], jnp.zeros((g, 1), jnp.bool_)], axis=1)]
            )  # [N, G]
            tail = jnp.where(jnp.repeat(seen_good, 2, axis=1), tail, jnp.zeros((), dtype))
        return jnp.concatenate([common, tail], axis=-1)

    def _success(self, state: ParticleState) -> jax.Array:
        """Every good agent touches an adversary (mpe2's ``is_terminal``)."""
        a = self.num_adv
        px, py = state.pos[:, 0], state.pos[:, 1]
        dx, dy = self.chase_pairs.delta(px, py)
        caught = (jnp.sqrt(dx * dx + dy * dy) < ADVERSARY_SIZE + GOOD_SIZE).astype(px.dtype)
        return jnp.all(self.chase_pairs.accumulate(jnp.zeros_like(caught), caught)[a:] > 0)

    def step(self, key: jax.Array, state: ParticleState, actions: jax.Array):
        if self.force_actions:
            # Forces [N, 2] in [-1, 1] as mpe2's five values: max(f, 0) - max(-f, 0) = f exactly.
            f = jnp.clip(actions, -1.0, 1.0)
            zero = jnp.zeros_like(f[:, :1])
            pos, neg = jnp.maximum(f, 0.0), jnp.maximum(-f, 0.0)
            actions = jnp.concatenate([zero, neg[:, :1], pos[:, :1], neg[:, 1:], pos[:, 1:]], axis=-1)
        return super().step(key, state, actions)

    def chase_distances(self, state: ParticleState) -> jax.Array:
        """``[A, G]`` distance from each adversary to each good agent."""
        px, py = state.pos[:, 0], state.pos[:, 1]
        dx, dy = self.chase_pairs.delta(px, py)  # [A * G], adversary-major
        return jnp.sqrt(dx * dx + dy * dy).reshape(self.num_adv, self.num_good)

    def _reward(self, state: ParticleState):
        a, n = self.num_adv, self.n
        px, py = state.pos[:, 0], state.pos[:, 1]
        dist = self.chase_distances(state)  # [A, G]
        contact = dist < ADVERSARY_SIZE + GOOD_SIZE
        caught = contact.reshape(-1).astype(px.dtype)  # [A * G]
        catches = jnp.sum(caught)
        caught_good = self.chase_pairs.accumulate(jnp.zeros_like(caught), caught)[a:]  # [G]
        penalty = boundary_penalty(jnp.abs(px[a:n])) + boundary_penalty(jnp.abs(py[a:n]))
        good = -CATCH_REWARD * caught_good - penalty
        if self.capture_reward == "individual":  # Eq. 3: each adversary's own contacts
            adv = CATCH_REWARD * jnp.sum(contact.astype(px.dtype), axis=1)
        else:
            adv = jnp.broadcast_to(CATCH_REWARD * catches, (a,))
        return jnp.concatenate([adv, good]), {"catches": catches, **self.tracking_metrics(state, dist)}

    def tracking_metrics(self, state: ParticleState, dist: jax.Array) -> dict[str, jax.Array]:
        """The tracking paper's metrics of ``state`` from ``dist [A, G]`` (see the class docstring)."""
        g = self.num_good
        covered = jnp.any(dist < ADVERSARY_SIZE + GOOD_SIZE, axis=0)  # [G]
        if len(self.adversary_pairs):
            dx, dy = self.adversary_pairs.delta(state.pos[:, 0], state.pos[:, 1])  # [A(A-1)/2]
            spread = jnp.mean(jnp.sqrt(dx * dx + dy * dy))
        else:
            spread = jnp.zeros((), dist.dtype)
        nearest = jnp.argmin(dist, axis=1)  # [A]; ties go to the lower index
        one_target = jnp.all(nearest == nearest[0])
        other_uncovered = jnp.any(~covered & (jnp.arange(g) != nearest[0]))
        clumped = one_target & other_uncovered
        return {
            "prey_covered": jnp.mean(covered.astype(dist.dtype)),
            "predator_spread": spread,
            "clumped": clumped.astype(dist.dtype),
        }

    def global_state(self, state: ParticleState) -> jax.Array:
        obs = self.observe(state)
        a, d_good = self.num_adv, self.obs_sizes[-1]
        return jnp.concatenate([obs[:a].reshape(-1), obs[a:, :d_good].reshape(-1)])

    def entities(self, state: ParticleState) -> Entities:
        kind = jnp.asarray([0] * self.num_adv + [1] * self.num_good + [2] * self.num_obstacles, jnp.int32)
        return Entities.build(state.pos, kind, vel=state.vel)

    def render(self, state: ParticleState, ax) -> None:
        colors = [ADVERSARY_RED] * self.num_adv + [GOOD_GREEN] * self.num_good
        colors += [LANDMARK_GREY] * self.num_obstacles
        draw_particles(ax, np.asarray(state.pos), self.bodies.size, colors, title=f"step {int(state.step)}")
