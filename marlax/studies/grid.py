"""Grids of config values: parsing ``KEY=V1,V2`` options, the cartesian product, value text.

A grid maps dotted config keys to the values to try; :func:`expand` gives every
combination in a fixed order (the first key varies slowest), each as a list of
``--set`` style overrides, so a grid run is an ordinary run with a few more overrides.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Mapping, Sequence
from typing import Any

from marlax.errors import MarlaxError
from marlax.experiment.config import split_setting
from marlax.experiment.rundir import slug


def split_values(text: str) -> list[str]:
    """``"none,full,[0,0,1]"`` -> ``["none", "full", "[0,0,1]"]``: commas inside brackets stay."""
    values: list[str] = []
    depth = 0
    current = ""
    for char in text:
        if char in "[{(":
            depth += 1
        elif char in "]})":
            depth -= 1
        if char == "," and depth == 0:
            values.append(current.strip())
            current = ""
        else:
            current += char
    values.append(current.strip())
    if any(not v for v in values):
        raise MarlaxError(f"grid values {text!r} contain an empty value")
    return values


def parse_option(text: str) -> tuple[str, list[str]]:
    """``"KEY=V1,V2"`` (a ``--grid`` option) -> ``("KEY", ["V1", "V2"])``."""
    key, raw = split_setting(text, "--grid", "KEY=V1,V2, e.g. sharing.scheme=none,full")
    return key, split_values(raw)


def value_text(value: Any) -> str:
    """The override text of a YAML value: scalars as written, lists and mappings as flow YAML."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple, dict)):
        return json.dumps(value, separators=(",", ":"))
    return str(value)


def expand(grid: Mapping[str, Sequence[Any]]) -> list[list[tuple[str, str]]]:
    """Every combination of ``grid``'s values as ``[(key, value text), ...]``, first key slowest."""
    for key, values in grid.items():
        if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) or not values:
            raise MarlaxError(f"grid key {key!r} needs a non-empty list of values")
    keys = list(grid)
    texts = [[value_text(v) for v in grid[k]] for k in keys]
    return [list(zip(keys, combo, strict=True)) for combo in itertools.product(*texts)]


def overrides(combo: Sequence[tuple[str, str]]) -> list[str]:
    """``[(key, text)]`` -> ``["key=text", ...]``."""
    return [f"{key}={text}" for key, text in combo]


__all__ = ["expand", "overrides", "parse_option", "slug", "split_values", "value_text"]
