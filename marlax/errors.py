"""Errors raised for bad configuration or input.

Every user-facing mistake raises :class:`MarlaxError` (a ``ValueError``) with a
one-line message naming what is wrong and what is allowed; the CLI prints that
line and exits with status 2.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class MarlaxError(ValueError):
    """A configuration or input error with a one-line, user-facing message."""


def suggest(name: str, choices: Iterable[str]) -> str:
    """Return ``" (did you mean: a, b?)"`` for the closest ``choices``, or ``""``."""
    close = difflib.get_close_matches(name, list(choices), n=3, cutoff=0.5)
    return f" (did you mean: {', '.join(close)}?)" if close else ""
