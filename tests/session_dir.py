"""A folder made once per test session, whichever pytest-xdist worker asks first."""

from __future__ import annotations

import contextlib
import pathlib
from collections.abc import Iterator

from filelock import FileLock


@contextlib.contextmanager
def session_dir(tmp_path_factory, request, name: str) -> Iterator[pathlib.Path]:
    """``NAME`` in the session's shared temporary folder (the workers' common parent under
    pytest-xdist), held under a file lock: the caller fills it unless an earlier holder did."""
    base = tmp_path_factory.getbasetemp()
    root = base.parent if hasattr(request.config, "workerinput") else base
    with FileLock(str(root / f"{name}.lock")):
        yield root / name
