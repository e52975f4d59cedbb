"""A scripted collector for level-based foraging: the script ``collect`` (:mod:`marlax.envs.scripted`).

Each agent picks a target among the food left: the nearest item it can load
alone (level at most its own), else the item the whole team can load (level at
most the agents' summed level) that is nearest to all agents together (least
summed Manhattan distance), the same for every agent, so helpers gather at one
item. Next to its target (Manhattan distance 1) an agent loads; otherwise it
heads for the nearest cell beside the target that no other agent holds,
stepping along the axis with the larger gap, the other axis when that move is
masked, and staying when neither is allowed. With probability ``WANDER`` an
agent takes a random valid action instead, which breaks the rare standoffs of
agents blocking each other. It reads the world's entities (positions and
levels), not the observation, so it sees the whole grid whatever the sight.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from marlax.envs.core import Entities, MultiAgentEnv
from marlax.envs.grid.lbf import EAST, LOAD, NONE, NORTH, SOUTH, WEST

WANDER = 0.05
_SIDES = np.asarray([[-1, 0], [1, 0], [0, -1], [0, 1]], np.int32)


def collect_actions(key: jax.Array, env: MultiAgentEnv, mask: jax.Array, entities: Entities) -> jax.Array:
    """Every agent's action ``[N]`` int32 (see the module docstring)."""
    n = env.spec.num_agents
    pos = entities.pos.astype(jnp.int32)
    level = entities.feat[:, 0].astype(jnp.int32)
    agents, agent_level = pos[:n], level[:n]  # [N, 2], [N]
    food, food_level = pos[n:], level[n:]  # [F, 2], [F]
    left = entities.present[n:]
    gap = jnp.abs(agents[:, None, :] - food[None, :, :]).sum(-1)  # [N, F]
    big = jnp.int32(1 << 20)
    alone = left[None, :] & (food_level[None, :] <= agent_level[:, None])
    nearest_alone = jnp.argmin(jnp.where(alone, gap, big), axis=1)  # [N]
    team = left & (food_level <= agent_level.sum())
    shared = jnp.argmin(jnp.where(team, gap.sum(0), big))  # []: the item nearest to all agents
    target = jnp.where(alone.any(1), nearest_alone, shared)  # [N]
    dist = gap[jnp.arange(n), target]
    # The free cell beside the target nearest to the agent (another agent may be loading on one).
    beside = food[target][:, None, :] + jnp.asarray(_SIDES)[None]  # [N, 4, 2]
    rows, cols = env.unwrapped.rows, env.unwrapped.cols
    inside = (beside >= 0).all(-1) & (beside[..., 0] < rows) & (beside[..., 1] < cols)
    taken = (beside[:, :, None, :] == agents[None, None, :, :]).all(-1)  # [N, 4, N]
    taken = (taken & ~jnp.eye(n, dtype=jnp.bool_)[:, None, :]).any(-1)
    on_food = ((beside[:, :, None, :] == food[None, None, :, :]).all(-1) & left[None, None, :]).any(-1)
    cost = jnp.abs(beside - agents[:, None, :]).sum(-1)
    cost = jnp.where(inside & ~taken & ~on_food, cost, big)
    delta = beside[jnp.arange(n), jnp.argmin(cost, axis=1)] - agents  # [N, 2] (row, col)
    toward_row = jnp.where(delta[:, 0] < 0, NORTH, SOUTH)
    toward_col = jnp.where(delta[:, 1] < 0, WEST, EAST)
    row_first = jnp.abs(delta[:, 0]) >= jnp.abs(delta[:, 1])
    first = jnp.where(row_first, toward_row, toward_col)
    second = jnp.where(row_first, toward_col, toward_row)
    second_useful = jnp.where(row_first, delta[:, 1] != 0, delta[:, 0] != 0)
    allowed = lambda a: jnp.take_along_axis(mask, a[:, None], axis=1)[:, 0]  # noqa: E731
    move = jnp.where(allowed(first), first, jnp.where(second_useful & allowed(second), second, NONE))
    act = jnp.where(dist <= 1, LOAD, move)
    act = jnp.where(team.any() | alone.any(1), act, NONE)  # nothing the team can load: wait
    wander_key, pick_key = jax.random.split(key)
    wander = jax.random.uniform(wander_key, (n,)) < WANDER
    random = jax.random.categorical(pick_key, jnp.where(mask, 0.0, -jnp.inf)).astype(jnp.int32)
    return jnp.where(wander, random, act).astype(jnp.int32)
