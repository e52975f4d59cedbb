"""YAML presets: named overrides of the config defaults, one per paper experiment.

A preset file's first line is a ``# description`` comment; its body is a nested
mapping of config fields to override. A top-level ``base: NAME`` key applies
preset ``NAME`` first, so shared learner settings are written once. Presets never define defaults of their
own: those live in :mod:`marlax.experiment.config`.
"""

from __future__ import annotations

import importlib.resources
from typing import Any

from marlax.errors import MarlaxError, suggest
from marlax.experiment.config import merge
from marlax.fields import parse_yaml

DEFAULT_PRESET = "ippo_spread"


def _folder():
    return importlib.resources.files("marlax") / "presets"


def available() -> dict[str, str]:
    """``{name: description}`` of every bundled preset."""
    out = {}
    for entry in sorted(_folder().iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".yaml"):
            first = entry.read_text().splitlines()[0] if entry.read_text() else ""
            out[entry.name[:-5]] = first.lstrip("# ").strip()
    return out


def load(name: str) -> dict[str, Any]:
    """The overrides of preset ``name``."""
    if not name or "/" in name or not (_folder() / f"{name}.yaml").is_file():
        names = available()
        raise MarlaxError(f"unknown preset {name!r}{suggest(name, names)}; see `marlax presets`")
    data = parse_yaml((_folder() / f"{name}.yaml").read_text()) or {}
    if not isinstance(data, dict):
        raise MarlaxError(f"preset {name!r} is not a mapping of config sections")
    base = data.pop("base", None)
    if base is not None:
        if base == name:
            raise MarlaxError(f"preset {name!r} names itself as its base")
        data = merge(load(base), data)
    return data
