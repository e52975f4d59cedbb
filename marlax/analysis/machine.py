"""The machine and code a result came from: CPU, cores, library versions, git commit."""

from __future__ import annotations

import os
import pathlib
import platform
import subprocess
from importlib import metadata
from typing import Any

UNKNOWN = "unknown"


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``, else the platform's processor string)."""
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or UNKNOWN


def _version(package: str) -> str:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return UNKNOWN


def describe() -> dict[str, Any]:
    """``{cpu, cores, usable_cores, jax, jaxlib, numpy, python, platform, host}`` of this machine."""
    from marlax.hostflags import usable_cores

    return {
        "cpu": cpu_model(),
        "cores": os.cpu_count() or 1,
        "usable_cores": usable_cores(),
        "jax": _version("jax"),
        "jaxlib": _version("jaxlib"),
        "numpy": _version("numpy"),
        "python": platform.python_version(),
        "platform": platform.platform(terse=True),
        "host": platform.node() or UNKNOWN,
    }


def commit(where: str | pathlib.Path | None = None) -> str:
    """The git commit of the marlax source (``+ uncommitted changes`` if the tree is dirty), or
    ``unknown`` outside a git checkout."""
    folder = pathlib.Path(where) if where is not None else pathlib.Path(__file__).resolve().parent

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", *args], cwd=folder, capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()

    try:
        head = git("rev-parse", "HEAD")
        dirty = bool(git("status", "--porcelain", "--untracked-files=no"))
    except (OSError, subprocess.SubprocessError):
        return UNKNOWN
    return f"{head} + uncommitted changes" if dirty else head or UNKNOWN
