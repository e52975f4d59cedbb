"""Map generation for the area coverage world: walls, connectivity and start poses.

Every map this module returns is connected: each free tile can be reached
from every other free tile by 4-neighbour moves. Random maps place
``num_walls`` walls on distinct random tiles, label the connected components of
the free tiles, keep the largest and turn every tile outside it into a wall.
The final wall fraction is therefore at least ``num_walls / (H * W)``. If the
largest component cannot hold all agents (only with very dense walls), the
map falls back to one without walls. The per-episode generators are pure JAX
and jittable; :func:`fixed_map` builds the one map of a fixed layout on the
host with numpy, by the same rules, so making an environment compiles nothing.
"""

from __future__ import annotations

import collections

import jax
import jax.numpy as jnp
import numpy as np


def component_labels(free: jax.Array) -> jax.Array:
    """``[H, W]`` int32 label of each free tile's 4-connected component; walls get ``H * W``.

    A component's label is the smallest flat index among its tiles. Labels
    spread by repeated neighbour minima (a dilation) plus pointer jumping,
    inside a ``while_loop`` that stops once no label changes.
    """
    h, w = free.shape
    big = h * w
    labels = jnp.where(free, jnp.arange(big, dtype=jnp.int32).reshape(h, w), big)

    def spread(lab: jax.Array) -> jax.Array:
        pad = jnp.pad(lab, 1, constant_values=big)
        low = jnp.minimum(
            jnp.minimum(pad[:-2, 1:-1], pad[2:, 1:-1]), jnp.minimum(pad[1:-1, :-2], pad[1:-1, 2:])
        )
        lab = jnp.where(free, jnp.minimum(lab, low), big)
        # Pointer jumping: a tile takes its label's label, which lies in the same component.
        flat = jnp.concatenate([lab.reshape(-1), jnp.array([big], jnp.int32)])
        return flat[lab]

    def cond(carry):
        return carry[1]

    def body(carry):
        lab, _ = carry
        new = spread(lab)
        return new, jnp.any(new != lab)

    labels, _ = jax.lax.while_loop(cond, body, (labels, jnp.array(True)))
    return labels


def largest_component(free: jax.Array) -> jax.Array:
    """``[H, W]`` bool mask of the largest 4-connected component of ``free`` (ties: lowest label)."""
    h, w = free.shape
    labels = component_labels(free)
    counts = jnp.zeros((h * w + 1,), jnp.int32).at[labels.reshape(-1)].add(1)
    counts = counts.at[h * w].set(0)
    return labels == jnp.argmax(counts)


def random_walls(key: jax.Array, shape: tuple[int, int], num_walls: int, num_agents: int) -> jax.Array:
    """``[H, W]`` bool walls with a single connected free region of at least ``num_agents`` tiles."""
    h, w = shape
    order = jax.random.permutation(key, h * w)
    walls = jnp.zeros((h * w,), jnp.bool_).at[order[:num_walls]].set(True).reshape(h, w)
    keep = largest_component(~walls)
    enough = jnp.sum(keep) >= num_agents
    return jnp.where(enough, ~keep, jnp.zeros_like(walls))


def place_agents(key: jax.Array, walls: jax.Array, num_agents: int) -> tuple[jax.Array, jax.Array]:
    """Distinct random free tiles and headings: ``(pos [N, 2] int32 (row, col), heading [N] int32)``."""
    h, w = walls.shape
    pos_key, heading_key = jax.random.split(key)
    scores = jnp.where(walls.reshape(-1), -1.0, jax.random.uniform(pos_key, (h * w,)))
    _, idx = jax.lax.top_k(scores, num_agents)
    pos = jnp.stack([idx // w, idx % w], axis=-1).astype(jnp.int32)
    heading = jax.random.randint(heading_key, (num_agents,), 0, 4, dtype=jnp.int32)
    return pos, heading


def fixed_map(seed: int, shape: tuple[int, int], num_walls: int, num_agents: int):
    """Host-side map and start poses from ``seed``: ``(walls [H, W] bool, pos [N, 2], heading [N])``."""
    h, w = shape
    rng = np.random.default_rng(seed)
    walls = np.zeros(h * w, bool)
    walls[rng.permutation(h * w)[:num_walls]] = True
    walls = walls.reshape(h, w)
    labels = np.full((h, w), -1)
    sizes = []
    for start in zip(*np.nonzero(~walls), strict=True):
        if labels[start] >= 0:
            continue
        labels[start] = len(sizes)
        queue, size = collections.deque([start]), 0
        while queue:
            r, c = queue.popleft()
            size += 1
            for rr, cc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
                if 0 <= rr < h and 0 <= cc < w and not walls[rr, cc] and labels[rr, cc] < 0:
                    labels[rr, cc] = len(sizes)
                    queue.append((rr, cc))
        sizes.append(size)
    keep = labels == int(np.argmax(sizes)) if sizes else np.zeros((h, w), bool)
    if keep.sum() < num_agents:
        keep = np.ones((h, w), bool)
    cells = rng.permutation(np.flatnonzero(keep))[:num_agents]
    pos = np.stack([cells // w, cells % w], axis=-1).astype(np.int32)
    heading = rng.integers(0, 4, num_agents).astype(np.int32)
    return ~keep, pos, heading
