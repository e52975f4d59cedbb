"""Checkpoints of the whole training state (orbax), keyed by update count."""

from __future__ import annotations

import pathlib
from typing import Any

import jax
import numpy as np
import orbax.checkpoint as ocp

from marlax.errors import MarlaxError


class Checkpoints:
    """Save and restore the batched :class:`~marlax.algos.RunnerState` of a run.

    Orbax writes each checkpoint to a temporary folder and renames it when
    complete, so an interrupted save leaves the previous checkpoint intact.
    """

    def __init__(self, folder: pathlib.Path, keep: int = 2):
        self.folder = folder
        self.manager = ocp.CheckpointManager(
            folder.absolute(),
            options=ocp.CheckpointManagerOptions(max_to_keep=keep, create=True),
            item_handlers=ocp.StandardCheckpointHandler(),  # also reads a checkpoint's array metadata
        )

    def latest(self) -> int | None:
        """The update count of the newest complete checkpoint, if any."""
        return self.manager.latest_step()

    def save(self, update: int, state: Any) -> None:
        self.manager.save(update, args=ocp.args.StandardSave(state))
        self.manager.wait_until_finished()

    def restore(self, update: int, like: Any) -> Any:
        """Restore the checkpoint at ``update`` into the structure (and shardings) of ``like``.

        Raises :class:`MarlaxError` naming the first array that differs when the checkpoint was
        written for another layout (another config, or an older marlax), before reading any data.
        """
        self._check_layout(update, _layout(self.manager.item_metadata(update)), _layout(like))
        abstract = jax.tree_util.tree_map(ocp.utils.to_shape_dtype_struct, like)
        return self.manager.restore(update, args=ocp.args.StandardRestore(abstract))

    def restore_field(self, update: int, field: str, like: Any = None) -> Any:
        """Only the subtree ``field`` of the state saved at ``update`` (e.g. ``"params"``), as numpy
        arrays, read without knowing the rest of the state's structure or reading its data.

        ``like`` (a tree of shapes for one seed, without the leading seed axis) is checked against
        what was saved first, as :meth:`restore` checks a whole state.
        """
        metadata = self.manager.item_metadata(update)
        if field not in metadata:
            raise MarlaxError(f"checkpoint {update} in {str(self.folder)!r} holds no {field!r}")
        if like is not None:
            stored = {k: (shape[1:], dtype) for k, (shape, dtype) in _layout(metadata[field]).items()}
            self._check_layout(update, stored, _layout(like), field + "/")
        like = {
            field: jax.tree_util.tree_map(lambda m: jax.ShapeDtypeStruct(m.shape, m.dtype), metadata[field])
        }
        restore_args = jax.tree_util.tree_map(lambda _: ocp.RestoreArgs(restore_type=np.ndarray), like)
        path = self.folder.absolute() / str(update) / "default"
        with ocp.PyTreeCheckpointer() as reader:
            out = reader.restore(path, args=ocp.args.PyTreeRestore(like, restore_args, partial_restore=True))
        return out[field]

    def _check_layout(self, update: int, stored: dict, wanted: dict, prefix: str = "") -> None:
        if stored != wanted:
            name = next(k for k in sorted(stored.keys() | wanted.keys()) if stored.get(k) != wanted.get(k))
            raise MarlaxError(
                f"checkpoint {update} in {str(self.folder)!r} does not fit this run's config: {prefix}{name} "
                f"is {_describe(stored.get(name))} there, {_describe(wanted.get(name))} here (saved by "
                "another config or an older marlax)"
            )

    def close(self) -> None:
        self.manager.close()


def _layout(tree: Any) -> dict[str, tuple[tuple[int, ...], str]]:
    """``{"a/b/c": (shape, dtype)}`` of every array in ``tree`` (a state, or orbax's metadata of one:
    field, key and index names are read alike)."""

    def name(entry: Any) -> str:
        for attr in ("name", "key", "idx"):
            if hasattr(entry, attr):
                return str(getattr(entry, attr))
        return str(entry)

    leaves = jax.tree_util.tree_flatten_with_path(tree)[0]
    return {"/".join(name(e) for e in path): (tuple(x.shape), str(x.dtype)) for path, x in leaves}


def _describe(entry: tuple[tuple[int, ...], str] | None) -> str:
    return "absent" if entry is None else f"{entry[1]}{list(entry[0])}"
