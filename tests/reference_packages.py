"""Reference packages that the ``test`` extra installs: a test that needs one fails, never skips, without it.

``require("mpe2.simple_spread_v4")`` imports a reference module or fails the
test module with a message naming it. ``tests/conftest.py`` also turns any
``pytest.importorskip`` of these packages into a failure, so a renamed or
missing reference module cannot silently skip its parity tests. Skips remain
for what the extras do not install.
"""

from __future__ import annotations

import importlib
import re
from types import ModuleType

import pytest

# Installed by `pip install -e ".[test]"` (pinned in pyproject.toml); gymnasium comes with all three worlds.
INSTALLED_BY_EXTRAS = frozenset({"mpe2", "pettingzoo", "lbforaging", "rware", "gymnasium", "jaxmarl", "ray"})

_SKIP_REASON = re.compile(r"(?:could not import|module) '([\w.]+)'")


def require(module: str) -> ModuleType:
    """Import ``module`` (from a reference package); fail with a clear message when it does not import."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        error = exc
    pytest.fail(
        f"reference module {module!r} does not import ({error}); the test extra installs the pinned "
        'reference packages: pip install -e ".[test]" (see pyproject.toml)',
        pytrace=False,
    )


def skipped_reference(reason: str) -> str | None:
    """The reference module an ``importorskip`` skip ``reason`` names, if the extras install its package."""
    match = _SKIP_REASON.search(reason)
    if match and match.group(1).split(".")[0] in INSTALLED_BY_EXTRAS:
        return match.group(1)
    return None
