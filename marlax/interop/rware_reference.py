"""Convert a live ``rware`` 2.0.0 warehouse into the equivalent marlax world and state.

``rware_state(env)`` reads a reset (or stepped) reference environment and
returns ``(Warehouse, WarehouseState)`` such that stepping both with the same
actions gives the same observations, rewards and episode ends (see
:mod:`marlax.envs.grid.rware` for the exceptions). ``rware`` itself is never
imported here: the converter only reads the object it is given.
"""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp
import numpy as np

from marlax.envs.grid.rware import LAYOUTS, Warehouse, WarehouseState
from marlax.errors import MarlaxError


def _options(ref: Any) -> dict[str, Any]:
    """Warehouse options equivalent to the reference's settings."""
    if ref.msg_bits:
        raise MarlaxError(f"rware_state needs msg_bits=0, got {ref.msg_bits}")
    if not ref.fast_obs or ref.image_obs or ref.image_dict_obs:
        raise MarlaxError("rware_state needs ObservationType.FLATTENED observations")
    if ref.normalised_coordinates:
        raise MarlaxError("rware_state needs normalised_coordinates=False")
    if not hasattr(ref, "column_height"):
        raise MarlaxError("rware_state needs a layout built from shelf parameters, not a layout string")
    h, w = ref.grid_size
    column_height = int(ref.column_height)
    rows, cols = (h - 2) // (column_height + 1), (w - 1) // 3
    named = [k for k, v in LAYOUTS.items() if v == (rows, cols)]
    options = {
        "layout": named[0] if named else "tiny",
        "num_agents": int(ref.n_agents),
        "request_queue_size": len(ref.request_queue),
        "sensor_range": int(ref.sensor_range),
        "max_steps": int(ref.max_steps or 0),
        "max_inactivity_steps": int(ref.max_inactivity_steps or 0),
        "reward_type": ref.reward_type.name.lower(),
        "column_height": column_height,
    }
    if not named:
        options.update(shelf_rows=rows, shelf_columns=cols)
    return options


def rware_state(env: Any) -> tuple[Warehouse, WarehouseState]:
    """``(marlax_env, marlax_state)`` equivalent to the reference ``env`` (wrappers are unwrapped).

    The state carries the agents' cells, directions, carried shelves and
    two-stage flags, every shelf's cell, the request queue in order, the step
    count and the steps since the last delivery. Shelf and agent indices are
    the reference's ids minus one.
    """
    ref = getattr(env, "unwrapped", env)
    if not ref.agents:
        raise MarlaxError("rware_state needs a reset reference environment")
    world = Warehouse(**_options(ref))
    if not np.array_equal(world.highway, np.asarray(ref.highways, bool)):
        raise MarlaxError("rware_state: the reference's highways differ from the marlax layout")
    if [s.id for s in ref.shelfs] != list(range(1, world.num_shelves + 1)):
        raise MarlaxError("rware_state: the reference's shelves are not numbered 1..S in layout order")
    agents, shelves = ref.agents, ref.shelfs
    fields = {
        "step": np.asarray(ref._cur_steps, np.int32),
        "agent_pos": np.asarray([[a.x, a.y] for a in agents], np.int32),
        "agent_dir": np.asarray([a.dir.value for a in agents], np.int32),
        "carrying": np.asarray(
            [a.carrying_shelf.id - 1 if a.carrying_shelf else -1 for a in agents], np.int32
        ),
        "has_delivered": np.asarray([bool(a.has_delivered) for a in agents], np.bool_),
        "shelf_pos": np.asarray([[s.x, s.y] for s in shelves], np.int32),
        "shelf_colour": np.zeros((len(shelves),), np.int32),
        "requests": np.asarray([s.id - 1 for s in ref.request_queue], np.int32),
        "inactive_steps": np.asarray(ref._cur_inactive_steps or 0, np.int32),
    }
    state = WarehouseState(**{k: jnp.asarray(v) for k, v in fields.items()})
    return world, state
