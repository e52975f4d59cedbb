"""The deployment tests' system dependency: the Prosody XMPP server, installed on first need.

``prosody_installed`` runs ``scripts/install_system_packages.sh`` once when ``prosody`` is not on
PATH (as root it installs the Debian package; otherwise it says how and the tests that need the
server fail with that message, never skip). Under pytest-xdist the workers share a file lock, so
only one runs apt-get and the others wait for it.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

import filelock
import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "install_system_packages.sh"


@pytest.fixture(scope="session")
def prosody_installed() -> str:
    """The path of ``prosody``, installing it first when it is missing."""
    if shutil.which("prosody") is None or shutil.which("prosodyctl") is None:
        with filelock.FileLock(str(Path(tempfile.gettempdir()) / "marlax-install-prosody.lock"), timeout=900):
            if shutil.which("prosody") is None or shutil.which("prosodyctl") is None:
                done = subprocess.run(["sh", str(SCRIPT)], capture_output=True, text=True, timeout=900)
                if done.returncode != 0:
                    pytest.fail(f"{SCRIPT.name} could not install Prosody:\n{done.stdout}{done.stderr}")
    path = shutil.which("prosody")
    assert path is not None, "prosody is still not on PATH after the install script"
    return path
