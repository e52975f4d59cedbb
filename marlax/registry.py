"""Registries of learners (``algo.name``) and networks (``network.kind``).

An entry names its config dataclass (the fields of its own config section) and
a ``build`` function. Built-in entries live in modules that register themselves
when imported; a registry imports those modules on first lookup, so listing or
looking up an entry never needs an edit here, and a new learner or network is
a new module that calls :meth:`Registry.register` (a test module may do so too).
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable
from typing import Any

from marlax.errors import MarlaxError, suggest


@dataclasses.dataclass(frozen=True)
class Entry:
    """One registered learner or network kind.

    Attributes:
        name: the value of the section's discriminator (``algo.name``, ``network.kind``).
        config: frozen dataclass of the section's fields; it has a field named
            like the discriminator whose default is ``name``.
        build: the factory (its signature is the registry's contract, see its users).
        description: one line for ``--help`` and listings.
    """

    name: str
    config: type
    build: Callable[..., Any]
    description: str = ""


class Registry:
    """Entries keyed by name; ``modules`` are imported on first lookup to register the built-ins."""

    def __init__(self, what: str, key: str, modules: tuple[str, ...]):
        self.what = what  # "learner", "network"
        self.key = key  # dotted discriminator, e.g. "algo.name"
        self._modules = modules
        self._entries: dict[str, Entry] = {}
        self._loaded = False

    def register(self, name: str, config: type, build: Callable[..., Any], description: str = "") -> None:
        """Add (or replace) the entry ``name``."""
        field = self.key.rsplit(".", 1)[-1]
        names = {f.name: f for f in dataclasses.fields(config)}
        if field not in names or names[field].default != name:
            raise TypeError(f"{config.__name__} needs a field {field!r} whose default is {name!r}")
        self._entries[name] = Entry(name, config, build, description)

    def unregister(self, name: str) -> None:
        """Remove the entry ``name`` (tests that register entries of their own clean up with it)."""
        self._entries.pop(name, None)

    def _load(self) -> None:
        if not self._loaded:
            self._loaded = True
            for module in self._modules:
                importlib.import_module(module)

    def get(self, name: str) -> Entry:
        """The entry ``name``; a :class:`MarlaxError` naming the registered ones otherwise."""
        self._load()
        if name not in self._entries:
            names = sorted(self._entries)
            registered = ", ".join(names)
            raise MarlaxError(
                f"unknown {self.key} {name!r}{suggest(name, names)}; registered {self.what}s: {registered}"
            )
        return self._entries[name]

    def entries(self) -> dict[str, Entry]:
        """Every registered entry, built-ins included, by name."""
        self._load()
        return dict(self._entries)


LEARNERS = Registry(
    "learner",
    "algo.name",
    (
        "marlax.algos.actor_critic",
        "marlax.algos.sac",
        "marlax.algos.iql",
        "marlax.algos.linear_q",
        "marlax.algos.maac",
        "marlax.algos.teams",
        "marlax.algos.mat",
    ),
)
NETWORKS = Registry(
    "network",
    "network.kind",
    (
        "marlax.networks.per_agent",
        "marlax.networks.mast",
        "marlax.networks.linear",
        "marlax.networks.graph",
        "marlax.networks.egnn",
        "marlax.networks.tile_embedding",
        "marlax.networks.mat",
    ),
)
