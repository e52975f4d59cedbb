"""The real GRF's tests' dependency: gfootball 2.10.2, built on first need.

``gfootball_installed`` runs ``scripts/install_gfootball.sh`` for this interpreter when it cannot
import gfootball (as root it installs the engine's Debian build packages, then pip builds the
engine: about 10 minutes on 2 cores the first time, seconds once pip has the wheel cached). A
failed install fails the tests that need it, never skips them. Under pytest-xdist the workers
share a file lock, so one builds and the others wait for it.
"""

from __future__ import annotations

import importlib
import subprocess
import sys
import tempfile
from pathlib import Path

import filelock
import pytest

ROOT = Path(__file__).resolve().parents[3]
SCRIPT = ROOT / "scripts" / "install_gfootball.sh"
BUILD_TIMEOUT_S = 3600


def _importable() -> bool:
    probe = "import gfootball.env, gym; assert gym.__version__ == '0.25.2'"
    return subprocess.run([sys.executable, "-c", probe], capture_output=True, timeout=120).returncode == 0


@pytest.fixture(scope="session")
def gfootball_installed() -> None:
    """gfootball imports in this interpreter (and in the worker processes it spawns)."""
    if not _importable():
        lock = Path(tempfile.gettempdir()) / "marlax-install-gfootball.lock"
        with filelock.FileLock(str(lock), timeout=BUILD_TIMEOUT_S):
            if not _importable():
                done = subprocess.run(
                    ["sh", str(SCRIPT), sys.executable],
                    capture_output=True,
                    text=True,
                    timeout=BUILD_TIMEOUT_S,
                )
                if done.returncode != 0:
                    tail = f"{done.stdout[-4000:]}{done.stderr[-4000:]}"
                    pytest.fail(f"{SCRIPT.name} could not install gfootball:\n{tail}")
        importlib.invalidate_caches()
    assert _importable(), "gfootball still does not import after the install script"
