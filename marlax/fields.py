"""Helpers for config dataclasses: fields with a one-line description, and validation."""

from __future__ import annotations

import dataclasses
from typing import Any

from marlax.errors import MarlaxError


def doc(default: Any, text: str) -> Any:
    """A dataclass field with a default and a one-line description (shown by ``--help``)."""
    if isinstance(default, (dict, list)):
        return dataclasses.field(default_factory=lambda: type(default)(default), metadata={"doc": text})
    return dataclasses.field(default=default, metadata={"doc": text})


def check(condition: bool, message: str) -> None:
    """Raise :class:`MarlaxError` with ``message`` unless ``condition`` holds."""
    if not condition:
        raise MarlaxError(message)
