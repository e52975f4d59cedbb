"""Partial observability of the particle worlds: which entities of a group each agent sees, and where.

The rules of mpe2 1.2.0 (``radius``, ``num_agent_neighbors`` /
``num_landmark_neighbors`` and ``knn_mode``), for one group of ``M`` entities
(the landmarks, or the other agents) seen by each of ``N`` agents:

* a group is *filtered* when its neighbour cap or the radius is set; an
  unfiltered group is seen whole, in entity order (full observability);
* an entity is visible when its distance to the agent is at most ``radius``
  (no radius: all are), and of the visible ones only the ``cap`` nearest are
  seen (no cap: all of them);
* ``"compact"`` lays the seen entities out nearest first in ``K`` slots, ``K``
  the cap (which may exceed ``M``) or ``M`` when only the radius is set;
  unused slots are zero;
* ``"masked"`` keeps the entity order and the ``M`` slots of full
  observability and zeros the entities not seen.

Distances tie only for coincident entities; ties go to the lower entity index.
Everything is static in shape: the selection is one ``top_k`` per group.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import jax
import jax.numpy as jnp

from marlax.errors import MarlaxError

KnnMode = Literal["compact", "masked"]
KNN_MODES = ("compact", "masked")
Slots = tuple[jax.Array, jax.Array]


def views(
    world: str,
    num_agent_neighbors: int | None,
    num_landmark_neighbors: int | None,
    radius: float | None,
    knn_mode: str,
) -> tuple[View, View]:
    """``(agent_view, landmark_view)`` from a world's options; invalid ones raise :class:`MarlaxError`."""
    caps = {"num_agent_neighbors": num_agent_neighbors, "num_landmark_neighbors": num_landmark_neighbors}
    for name, cap in caps.items():
        if cap is not None and (isinstance(cap, bool) or int(cap) != cap or cap < 1):
            raise MarlaxError(f"{world}: {name} must be a positive integer or None, got {cap!r}")
    if radius is not None and (isinstance(radius, bool) or not (math.isfinite(radius) and radius > 0)):
        raise MarlaxError(f"{world}: radius must be a positive finite number or None, got {radius!r}")
    if knn_mode not in KNN_MODES:
        raise MarlaxError(f"{world}: knn_mode must be one of {', '.join(KNN_MODES)}, got {knn_mode!r}")
    radius = None if radius is None else float(radius)
    agent, landmark = (None if cap is None else int(cap) for cap in caps.values())
    return View(agent, radius, knn_mode), View(landmark, radius, knn_mode)


@dataclasses.dataclass(frozen=True)
class View:
    """How the agents see one group: its neighbour ``cap``, the shared ``radius`` and ``mode``."""

    cap: int | None = None
    radius: float | None = None
    mode: str = "compact"

    @property
    def filters(self) -> bool:
        """Whether the group is filtered at all (otherwise it is seen whole, in order)."""
        return self.cap is not None or self.radius is not None

    @property
    def compact(self) -> bool:
        """Whether the slots are nearest-first (filtered, ``"compact"``) rather than in entity order."""
        return self.filters and self.mode == "compact"

    def width(self, m: int) -> int:
        """Slots per agent for a group of ``m`` entities."""
        if self.compact and self.cap is not None:
            return int(self.cap)
        return int(m)

    def slots(self, dx: jax.Array, dy: jax.Array) -> tuple[jax.Array, jax.Array]:
        """``(index [N, K] int32, seen [N, K] bool)``: the entity in each slot and whether it shows.

        ``dx, dy [N, M]`` are the entities' positions relative to each agent.
        """
        n, m = dx.shape
        k_slots = self.width(m)
        if not self.filters:
            return jnp.broadcast_to(jnp.arange(m, dtype=jnp.int32), (n, m)), jnp.ones((n, m), jnp.bool_)
        dist = jnp.sqrt(dx * dx + dy * dy)
        if self.compact:
            k = min(k_slots, m)
            if k == 0:
                index = jnp.zeros((n, 0), jnp.int32)
                seen = jnp.zeros((n, 0), jnp.bool_)
            else:
                _, index = jax.lax.top_k(-dist, k)  # nearest first; equal distances keep entity order
                index = index.astype(jnp.int32)
                seen = jnp.ones((n, k), jnp.bool_)
                if self.radius is not None:
                    seen = jnp.take_along_axis(dist, index, axis=1) <= self.radius
            pad = k_slots - k
            index = jnp.concatenate([index, jnp.zeros((n, pad), jnp.int32)], axis=1)
            seen = jnp.concatenate([seen, jnp.zeros((n, pad), jnp.bool_)], axis=1)
            return index, seen
        index = jnp.broadcast_to(jnp.arange(m, dtype=jnp.int32), (n, m))
        seen = jnp.ones((n, m), jnp.bool_)
        if self.radius is not None:
            seen = dist <= self.radius
        if self.cap is not None and self.cap < m:
            # The visible entities are the nearest ones, so "visible and among the cap nearest" is the rule.
            _, near = jax.lax.top_k(-dist, int(self.cap))
            seen = seen & jnp.any(near[:, :, None] == jnp.arange(m)[None, None, :], axis=1)
        return index, seen

    def gather(self, values: jax.Array, index: jax.Array, seen: jax.Array) -> jax.Array:
        """``values [N, M, ...]`` per slot ``[N, K, ...]``: the slot's entity where seen, else zero."""
        n, k = index.shape
        if values.shape[1] == 0 or k == 0:
            return jnp.zeros((n, k) + values.shape[2:], values.dtype)
        extra = (1,) * (values.ndim - 2)
        if self.compact:
            values = jnp.take_along_axis(values, index.reshape((n, k) + extra), axis=1)
        return jnp.where(seen.reshape((n, k) + extra), values, jnp.zeros((), values.dtype))

    def relative(self, dx: jax.Array, dy: jax.Array) -> tuple[jax.Array, jax.Array, Slots]:
        """``(dx [N, K], dy [N, K], (index, seen))``: the relative positions as the agents see them."""
        index, seen = self.slots(dx, dy)
        if not self.filters:
            return dx, dy, (index, seen)
        return self.gather(dx, index, seen), self.gather(dy, index, seen), (index, seen)
