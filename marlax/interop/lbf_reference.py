"""Converters between ``lbforaging`` 2.0.0 environments and marlax level-based foraging.

``lbforaging_state(env)`` reads a live, reset ``ForagingEnv`` (gymnasium
wrappers are unwrapped) and returns the marlax world built with the same
options plus its current state, so the two can be stepped side by side.
``write_lbforaging_state(env, state)`` goes the other way, placing a marlax
state into a reference environment (for parity checks from hand-built states).
``lbforaging`` is imported by neither: it only has to be installed for the
environments passed in.
"""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp
import numpy as np

from marlax.envs.grid.lbf import LBFState, LevelBasedForaging
from marlax.errors import MarlaxError


def _unwrap(env: Any) -> Any:
    base = getattr(env, "unwrapped", env)
    if not hasattr(base, "players") or not hasattr(base, "field"):
        raise MarlaxError(f"expected an lbforaging ForagingEnv, got {type(base).__name__}")
    return base


def _single(values: Any, what: str) -> int:
    """The one value of a per-player or per-food range the reference stores as an array."""
    arr = np.atleast_1d(np.asarray(values))
    if arr.size and np.any(arr != arr.flat[0]):
        raise MarlaxError(
            f"lbforaging_state: per-item {what} {arr.tolist()} are not supported; use one value"
        )
    return int(arr.flat[0])


def lbforaging_options(env: Any) -> dict[str, Any]:
    """The :class:`LevelBasedForaging` options equivalent to a reference ``ForagingEnv``."""
    ref = _unwrap(env)
    rows, cols = ref.field.shape
    if ref.sight < 1:
        raise MarlaxError(f"lbforaging_state: sight {ref.sight} is not supported; need at least 1")
    return {
        "size": int(rows),
        "cols": 0 if cols == rows else int(cols),
        "num_agents": len(ref.players),
        "num_food": int(ref.max_num_food),
        "sight": int(ref.sight),
        "min_player_level": _single(ref.min_player_level, "min_player_level"),
        "max_player_level": _single(ref.max_player_level, "max_player_level"),
        "min_food_level": _single(ref.min_food_level, "min_food_level"),
        "max_food_level": 0 if ref.max_food_level is None else _single(ref.max_food_level, "max_food_level"),
        "force_coop": bool(ref.force_coop),
        "penalty": float(ref.penalty),
        "normalize_reward": bool(ref._normalize_reward),
        "observe_agent_levels": bool(ref._observe_agent_levels),
        "grid_observation": bool(ref._grid_observation),
        "max_steps": int(ref._max_episode_steps),
    }


def lbforaging_state(env: Any, **options: Any) -> tuple[LevelBasedForaging, LBFState]:
    """``(marlax_env, marlax_state)`` equivalent to the reference ``env`` as it stands now.

    ``options`` override the derived :class:`LevelBasedForaging` options, e.g.
    ``reference_collisions=True`` to reproduce the reference's cell sharing.
    Food fills the slots in row-major order of position; unused slots are
    empty. The step count and the episode's spawned food total carry over.
    """
    ref = _unwrap(env)
    if ref.players[0].position is None:
        raise MarlaxError("lbforaging_state: the reference environment has not been reset")
    marlax_env = LevelBasedForaging(**{**lbforaging_options(ref), **options})
    rows, cols = np.nonzero(ref.field)
    f = marlax_env.f
    if rows.size > f:
        raise MarlaxError(f"lbforaging_state: {rows.size} food items do not fit in {f} slots")
    food_pos = np.zeros((f, 2), np.int32)
    food_level = np.zeros((f,), np.int32)
    food_pos[: rows.size, 0], food_pos[: rows.size, 1] = rows, cols
    food_level[: rows.size] = ref.field[rows, cols]
    state = LBFState(
        step=jnp.asarray(int(ref.current_step), jnp.int32),
        player_pos=jnp.asarray([tuple(p.position) for p in ref.players], jnp.int32).reshape(-1, 2),
        player_level=jnp.asarray([int(p.level) for p in ref.players], jnp.int32),
        food_pos=jnp.asarray(food_pos),
        food_level=jnp.asarray(food_level),
        food_total=jnp.asarray(int(ref._food_spawned), jnp.int32),
    )
    return marlax_env, state


def write_lbforaging_state(env: Any, state: LBFState) -> None:
    """Place the marlax ``state`` into the reference ``env`` (players, field, step, food total)."""
    ref = _unwrap(env)
    field = np.zeros_like(ref.field)
    for (r, c), level in zip(np.asarray(state.food_pos), np.asarray(state.food_level), strict=True):
        if level > 0:
            field[r, c] = level
    ref.field = field
    for player, pos, level in zip(
        ref.players, np.asarray(state.player_pos), np.asarray(state.player_level), strict=True
    ):
        player.setup((int(pos[0]), int(pos[1])), int(level), ref.field.shape)
        player.reward = 0
    ref.current_step = int(state.step)
    ref._food_spawned = int(state.food_total)
    ref._game_over = False
    ref._gen_valid_moves()
