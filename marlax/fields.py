"""Helpers for config dataclasses: fields with a one-line description, and validation.

:func:`coerce` turns a value read from YAML or the command line into a field's (or a world
option's) annotation; :func:`apply` applies nested updates to any config dataclass. Both sit
here, under every layer that reads settings (worlds, learners, the experiment config).
"""

from __future__ import annotations

import dataclasses
import inspect
import types
import typing
from collections.abc import Mapping
from typing import Any

import yaml

from marlax.errors import MarlaxError, suggest

# libyaml's parser where PyYAML was built with it: the same documents as ``yaml.safe_load``, parsed
# several times faster (planning the bundled studies parses about 4,600 settings and presets).
_SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def parse_yaml(text: str) -> Any:
    """``yaml.safe_load(text)``, with libyaml's parser where available."""
    return yaml.load(text, Loader=_SAFE_LOADER)  # noqa: S506 (a safe loader)


def doc(default: Any, text: str) -> Any:
    """A dataclass field with a default and a one-line description (shown by ``--help``)."""
    if isinstance(default, (dict, list)):
        return dataclasses.field(default_factory=lambda: type(default)(default), metadata={"doc": text})
    return dataclasses.field(default=default, metadata={"doc": text})


def check(condition: bool, message: str) -> None:
    """Raise :class:`MarlaxError` with ``message`` unless ``condition`` holds."""
    if not condition:
        raise MarlaxError(message)


def coerce(value: Any, annotation: Any, what: str) -> Any:
    """Convert ``value`` to ``annotation`` (int, float, bool, str, tuples, unions, literals).

    Raises :class:`MarlaxError` naming ``what`` when the value does not fit.
    """
    if annotation is Any or annotation is inspect.Parameter.empty:
        return value
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        for arg in args:
            if arg is type(None):
                continue
            try:
                return coerce(value, arg, what)
            except MarlaxError:
                continue
        raise MarlaxError(f"{what}: {value!r} is not a valid {_type_name(annotation)}")
    if origin is typing.Literal:
        if value not in args:
            raise MarlaxError(f"{what}: {value!r} is not one of {', '.join(map(repr, args))}")
        return value
    if origin in (tuple, list) or annotation in (tuple, list):
        if isinstance(value, str) or not isinstance(value, (list, tuple)):
            raise MarlaxError(f"{what}: expected a list, got {value!r}")
        if args and len(args) == 2 and args[1] is Ellipsis:
            return tuple(coerce(v, args[0], what) for v in value)
        if args:
            if len(args) != len(value):
                raise MarlaxError(f"{what}: expected {len(args)} values, got {len(value)}")
            return tuple(coerce(v, a, what) for v, a in zip(value, args, strict=True))
        return tuple(value)
    if annotation is bool:
        if isinstance(value, bool):
            return value
        raise MarlaxError(f"{what}: expected true or false, got {value!r}")
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise MarlaxError(f"{what}: expected an integer, got {value!r}")
        return value
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise MarlaxError(f"{what}: expected a number, got {value!r}")
        return float(value)
    if annotation is str:
        if not isinstance(value, str):
            raise MarlaxError(f"{what}: expected a string, got {value!r}")
        return value
    return value


def _type_name(annotation: Any) -> str:
    return getattr(annotation, "__name__", str(annotation).replace("typing.", ""))


def apply(config: Any, updates: Mapping[str, Any], where: str = "") -> Any:
    """A copy of the config dataclass ``config`` with nested ``updates`` applied and validated.

    A field whose metadata names a ``registry`` (:class:`marlax.registry.Registry`) is a registered
    section: a mapping for it switches to the entry its discriminator names before the other
    fields apply. ``where`` prefixes the dotted keys in error messages.
    """
    cls = type(config)
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    changes = {}
    for key, value in updates.items():
        dotted = f"{where}{key}"
        if key not in names:
            raise MarlaxError(
                f"unknown config key {dotted!r}{suggest(key, names)}; allowed: {', '.join(names)}"
            )
        current = getattr(config, key)
        registry = _registry_of(cls, key)
        if registry is not None and isinstance(value, Mapping):
            current = _switch_entry(registry, current, value, dotted)
        if dataclasses.is_dataclass(current):
            if not isinstance(value, Mapping):
                raise MarlaxError(f"{dotted} is a section; set its fields, e.g. {dotted}.{names[0]}=...")
            changes[key] = apply(current, value, dotted + ".")
        elif key == "options" and isinstance(current, Mapping):
            if not isinstance(value, Mapping):
                raise MarlaxError(f"{dotted} must be a mapping of option names to values")
            changes[key] = {**current, **value}
        else:
            changes[key] = coerce(value, hints[key], dotted)
    return dataclasses.replace(config, **changes)


def _registry_of(cls: type, key: str) -> Any:
    for f in dataclasses.fields(cls):
        if f.name == key:
            return f.metadata.get("registry")
    return None


def _switch_entry(registry: Any, current: Any, value: Mapping[str, Any], where: str) -> Any:
    """The section to apply ``value`` to: ``current``, or the defaults of the entry ``value`` names
    (its discriminator field) when that differs from ``current``'s; a field that the chosen entry
    does not have is then an error naming the entry and its fields."""
    field = registry.key.rsplit(".", 1)[-1]
    name = value.get(field, getattr(current, field))
    if not isinstance(name, str):
        raise MarlaxError(f"{where}.{field} must be a name, got {name!r}")
    entry = registry.get(name)
    if type(current) is not entry.config:
        current = entry.config()
    names = [f.name for f in dataclasses.fields(entry.config)]
    for key in value:
        if key not in names:
            raise MarlaxError(
                f"{where}.{key} does not belong to {registry.key}={name}{suggest(key, names)}; "
                f"its fields: {', '.join(names)}"
            )
    return current
