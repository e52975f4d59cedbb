"""The run directory: what a run leaves on disk, written atomically.

Layout: ``config.yaml`` (the resolved config), ``metrics.csv`` (one row per
seed and update, or per block of ``train.log_every`` updates), ``eval.csv`` (one
row per seed and evaluation mode), ``checkpoints/`` (orbax, the last two kept), ``plots/``, ``videos/`` and
``summary.json``. Every file is written to a temporary name in the same folder
and renamed into place, so an interrupted write never leaves half a file.
"""

from __future__ import annotations

import csv
import gzip
import io
import json
import os
import pathlib
import re
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import yaml

from marlax.errors import MarlaxError
from marlax.fields import parse_yaml
from marlax.files import atomic_write

CONFIG = "config.yaml"
METRICS = "metrics.csv"
EVAL = "eval.csv"
SUMMARY = "summary.json"


def csv_text(rows: Sequence[Mapping[str, Any]]) -> str:
    """CSV text with the union of the rows' keys as header (first-seen order)."""
    header: list[str] = []
    for row in rows:
        header.extend(k for k in row if k not in header)
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=header, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return out.getvalue()


def read_csv(path: pathlib.Path) -> list[dict[str, str]]:
    """Rows of a CSV file as dicts of strings (empty list if missing). Without ``path``, its gzipped
    copy ``path.gz`` is read: a report folder kept in a repository may hold its long CSVs so
    (``docs/results/``)."""
    if path.exists():
        with path.open() as f:
            return list(csv.DictReader(f))
    packed = path.with_name(path.name + ".gz")
    if not packed.exists():
        return []
    with gzip.open(packed, "rt", newline="") as f:
        return list(csv.DictReader(f))


class RunDir:
    """A run directory at ``path``."""

    def __init__(self, path: str | os.PathLike):
        self.path = pathlib.Path(path)

    @property
    def checkpoints(self) -> pathlib.Path:
        return self.path / "checkpoints"

    @property
    def plots(self) -> pathlib.Path:
        return self.path / "plots"

    @property
    def videos(self) -> pathlib.Path:
        return self.path / "videos"

    def is_run(self) -> bool:
        return (self.path / CONFIG).is_file()

    def require_run(self) -> RunDir:
        """Raise :class:`MarlaxError` unless this is a run directory."""
        if not self.path.exists():
            raise MarlaxError(f"run directory {str(self.path)!r} does not exist")
        if not self.is_run():
            raise MarlaxError(f"{str(self.path)!r} is not a marlax run directory (it has no {CONFIG})")
        return self

    def create(self, config: Mapping[str, Any]) -> None:
        """Start a new run here; refuses a folder that already holds files."""
        if self.path.exists() and any(self.path.iterdir()):
            raise MarlaxError(f"{str(self.path)!r} exists and is not empty; choose another --run-dir")
        try:
            atomic_write(self.path / CONFIG, yaml.safe_dump(dict(config), sort_keys=False))
        except OSError as err:
            raise MarlaxError(
                f"cannot create the run directory {str(self.path)!r} ({err.strerror or err}); choose another "
                "--run-dir"
            ) from None

    def config(self) -> dict[str, Any]:
        self.require_run()
        try:
            data = parse_yaml((self.path / CONFIG).read_text())
        except yaml.YAMLError as err:
            where = getattr(err, "problem_mark", None)
            line = f" (line {where.line + 1})" if where is not None else ""
            raise MarlaxError(f"{self.path / CONFIG} is not valid YAML{line}") from None
        if not isinstance(data, dict):
            raise MarlaxError(f"{self.path / CONFIG} is not a valid config")
        return data

    def write_rows(self, name: str, rows: Sequence[Mapping[str, Any]]) -> None:
        atomic_write(self.path / name, csv_text(rows))

    def read_rows(self, name: str) -> list[dict[str, str]]:
        return read_csv(self.path / name)

    def write_json(self, name: str, data: Mapping[str, Any]) -> None:
        atomic_write(self.path / name, json.dumps(dict(data), indent=2, sort_keys=True) + "\n")

    def read_json(self, name: str) -> dict[str, Any]:
        path = self.path / name
        return json.loads(path.read_text()) if path.exists() else {}


def float_rows(rows: Iterable[Mapping[str, str]]) -> list[dict[str, float]]:
    """Parse every value of string rows as float."""
    return [{k: float(v) if v not in ("", None) else float("nan") for k, v in row.items()} for row in rows]


def slug(text: str) -> str:
    """A folder-safe label: lower case, runs of other characters become one ``-``."""
    out = re.sub(r"[^a-z0-9.+]+", "-", text.lower()).strip("-")
    return out.replace("+", "plus") or "run"
