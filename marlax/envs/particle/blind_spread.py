"""Blind particle spread (BPS, BPS-h) of the SePS paper: colour groups each seek their own landmark."""

from __future__ import annotations

import random

import jax
import jax.numpy as jnp
import numpy as np

from marlax.envs.core import Discrete, Entities, EnvSpec
from marlax.envs.particle import physics
from marlax.envs.particle.physics import ParticleState
from marlax.envs.particle.render import draw_particles, palette
from marlax.envs.particle.world import ParticleWorld
from marlax.errors import MarlaxError

AGENT_SIZE = 0.15
LANDMARK_SIZE = 0.05
AGENT_SPAWN = 1.0
LANDMARK_SPAWN = 3.0


def colour_permutation(colour: int, size: int) -> np.ndarray:
    """The fixed BPS-h permutation of colour ``colour``: ``obs = x[perm]``.

    It is the shuffle ``random.Random(colour)`` applies to a list of ``size``
    items, so it is the same on every machine and run, and differs between colours.
    """
    order = list(range(size))
    random.Random(colour).shuffle(order)
    return np.asarray(order, np.int32)


class BlindSpread(ParticleWorld):
    """Agents in colour groups; each must reach the landmark of its colour, which it cannot see.

    ``groups[k]`` agents have colour ``k`` (agents ``0..N-1`` in group order,
    ``N = sum(groups)``) and there is one landmark per colour (``K =
    len(groups)``). Agents (radius 0.15) do not collide; they start uniform in
    ``(-1, 1)^2`` and landmarks uniform in ``(-3, 3)^2``. Motion follows the
    MPE particle physics with discrete moves (no-op, left, right, down, up).

    State (:class:`~marlax.envs.particle.physics.ParticleState`), with ``E = N + K``:
        step ``[]`` int32; pos ``[E, 2]`` float32 (agents, then landmark of
        colour ``0..K-1``); vel ``[E, 2]`` float32.

    Observation ``[N, 4 + 2K]`` float32: own velocity ``[2]``, own position
    ``[2]``, every landmark's position relative to the agent ``[K, 2]`` in
    colour order. Nothing reveals the agent's colour or other agents. With
    ``permute_obs`` (BPS-h) the vector of an agent of colour ``c`` is
    reordered by the fixed permutation ``colour_permutation(c, D)``, so each
    colour has its own observation space.

    Reward ``[N]``: ``reward_scale`` times minus the distance from each agent
    to its own colour's landmark, after the move (not shared). Episodes never
    terminate and are truncated once ``step >= max_cycles`` (25 by default,
    MPE's episode length).

    The SePS authors' 2020 scenario, as their code ran it (the paper itself
    gives neither): ``reward_scale=0.5`` (each agent is paid 0.5 x minus its
    distance), ``velocity_first=True`` (the original MPE's integration order:
    the velocity is damped, pushed and capped before the position moves with
    it; mpe2, and marlax by default, move the position with the old velocity
    first) and ``max_cycles=50`` (the authors' README: the paper used an
    episode limit of 50). The SePS presets set all three; the defaults keep
    marlax's earlier world.

    Cost grows linearly in ``N``: agents do not collide (no pair table), the
    observation is ``[N, 4 + 2K]`` and the reward one static gather, so the
    200-agent BPS-h builds and steps like the 15-agent one, only wider.

    ``global_state`` ``[4N + 2K]``: agent positions ``[N, 2]``, agent
    velocities ``[N, 2]`` and landmark positions ``[K, 2]``, flattened (compact,
    unlike the concatenated observations, for worlds with hundreds of agents).
    ``info["mean_distance"]`` is the mean distance to the own landmark.
    ``agent_types`` are the colours. ``entities`` kinds: 0 agent, ``1 + k``
    landmark of colour ``k``.
    """

    # How evaluation reduces each info metric over an episode (envs.core.METRIC_KINDS).
    metric_kinds = {"mean_distance": "mean"}

    def __init__(
        self,
        groups: tuple[int, ...] = (5, 5, 5),
        permute_obs: bool = False,
        max_cycles: int = 25,
        reward_scale: float = 1.0,
        velocity_first: bool = False,
    ):
        """Build the world.

        Args:
            groups: agents per colour, e.g. (5, 5, 5); one landmark per colour.
            permute_obs: reorder each colour's observation by its own fixed permutation (BPS-h).
            max_cycles: truncate after this many steps (25: MPE's; the SePS presets use 50).
            reward_scale: each agent is paid this times minus its distance to its own landmark.
            velocity_first: the original MPE's integration order (velocity updated before the position).
        """
        groups = tuple(int(g) for g in groups)
        if not groups or any(g < 1 for g in groups):
            raise MarlaxError(
                f"bps: groups must be a non-empty list of positive agent counts, got {list(groups)}"
            )
        if max_cycles < 1:
            raise MarlaxError(f"bps: max_cycles must be at least 1, got {max_cycles}")
        if not reward_scale > 0:
            raise MarlaxError(f"bps: reward_scale must be > 0, got {reward_scale}")
        self.reward_scale = float(reward_scale)
        self.velocity_first = bool(velocity_first)
        self.groups = groups
        self.permute = bool(permute_obs)
        self.max_cycles = int(max_cycles)
        k = len(groups)
        n = sum(groups)
        self.n, self.k = n, k
        self.colour = np.repeat(np.arange(k), groups).astype(np.int32)  # [N]
        self.bodies = physics.Bodies.make(
            size=[AGENT_SIZE] * n + [LANDMARK_SIZE] * k,
            movable=[True] * n + [False] * k,
            collide=[False] * (n + k),
        )
        self.spawn = np.asarray([AGENT_SPAWN] * n + [LANDMARK_SPAWN] * k)
        obs_size = 4 + 2 * k
        self.perm = np.stack([colour_permutation(int(c), obs_size) for c in self.colour])  # [N, D]
        self.spec = EnvSpec(
            name="bps_h-v0" if self.permute else "bps-v0",
            num_agents=n,
            obs_sizes=(obs_size,) * n,
            action_spaces=(Discrete(physics.NUM_MOVES),) * n,
            agent_types=tuple(int(c) for c in self.colour),
            episode_limit=self.max_cycles,
            shared_reward=False,
            state_dim=4 * n + 2 * k,
            terminates=False,
        )

    def _reward(self, state: ParticleState) -> tuple[jax.Array, dict[str, jax.Array]]:
        distance = self.distance(state)
        return -self.reward_scale * distance, {"mean_distance": jnp.mean(distance)}

    def distance(self, state: ParticleState) -> jax.Array:
        """``[N]``: each agent's distance to the landmark of its colour."""
        own = state.pos[self.n + self.colour]  # [N, 2] static gather
        d = own - state.pos[: self.n]
        return jnp.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2)

    def observe(self, state: ParticleState) -> jax.Array:
        n, k = self.n, self.k
        px, py = state.pos[:, 0], state.pos[:, 1]  # [E]; x and y apart vectorise better
        lx, ly = px[n:] - px[:n, None], py[n:] - py[:n, None]  # [N, K] landmark minus agent
        rel = jnp.stack([lx, ly], axis=-1).reshape(n, 2 * k)
        obs = jnp.concatenate([state.vel[:n], state.pos[:n], rel], axis=-1)  # [N, D]
        if not self.permute:
            return obs
        # Agents of a colour are contiguous: permute each colour's block of rows by its columns.
        blocks, start = [], 0
        for c, count in enumerate(self.groups):
            blocks.append(obs[start : start + count][:, colour_permutation(c, obs.shape[1])])
            start += count
        return jnp.concatenate(blocks, axis=0)

    def global_state(self, state: ParticleState) -> jax.Array:
        n = self.n
        return jnp.concatenate(
            [state.pos[:n].reshape(-1), state.vel[:n].reshape(-1), state.pos[n:].reshape(-1)]
        )

    def entities(self, state: ParticleState) -> Entities:
        kind = np.concatenate([np.zeros(self.n, np.int32), 1 + np.arange(self.k, dtype=np.int32)])
        return Entities.build(state.pos, kind, vel=state.vel)

    def render(self, state: ParticleState, ax) -> None:
        colours = palette(self.k)
        agent_colours = [colours[c] for c in self.colour]
        # Landmarks are small; draw them as rings three times their radius so they stay visible.
        sizes = np.concatenate([self.bodies.size[: self.n], 3 * self.bodies.size[self.n :]])
        filled = [True] * self.n + [False] * self.k
        draw_particles(
            ax, np.asarray(state.pos), sizes, agent_colours + colours, filled, f"step {int(state.step)}"
        )
