"""Checkpoints of the whole training state (orbax), keyed by update count."""

from __future__ import annotations

import pathlib
from typing import Any

import jax
import orbax.checkpoint as ocp


class Checkpoints:
    """Save and restore the batched :class:`~marlax.algos.RunnerState` of a run.

    Orbax writes each checkpoint to a temporary folder and renames it when
    complete, so an interrupted save leaves the previous checkpoint intact.
    """

    def __init__(self, folder: pathlib.Path, keep: int = 2):
        self.manager = ocp.CheckpointManager(
            folder.absolute(), options=ocp.CheckpointManagerOptions(max_to_keep=keep, create=True)
        )

    def latest(self) -> int | None:
        """The update count of the newest complete checkpoint, if any."""
        return self.manager.latest_step()

    def save(self, update: int, state: Any) -> None:
        self.manager.save(update, args=ocp.args.StandardSave(state))
        self.manager.wait_until_finished()

    def restore(self, update: int, like: Any) -> Any:
        """Restore the checkpoint at ``update`` into the structure (and shardings) of ``like``."""
        abstract = jax.tree_util.tree_map(ocp.utils.to_shape_dtype_struct, like)
        return self.manager.restore(update, args=ocp.args.StandardRestore(abstract))

    def close(self) -> None:
        self.manager.close()
