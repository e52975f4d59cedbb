"""The single source of truth for configuration: frozen, typed dataclasses.

Every field has a default and a one-line description (``doc`` metadata), shown
by ``marlax train --help``. YAML presets and ``--set a.b=value`` overrides only
replace fields; they are validated against the annotations here, so an unknown
key, a value of the wrong type or one out of range is a one-line
:class:`~marlax.errors.MarlaxError`. Derived values are properties.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from typing import Any

import yaml

from marlax.curriculum.config import CurriculumConfig
from marlax.errors import MarlaxError
from marlax.fields import apply, check, doc, parse_yaml
from marlax.registry import LEARNERS, NETWORKS, Registry
from marlax.sharing.seps import SePSConfig


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """Which world to train in."""

    id: str = doc("simple_spread-v3", "registered environment id (see `marlax envs`)")
    options: dict[str, Any] = doc({}, "options passed to marlax.make, e.g. {num_agents: 3}")


@dataclasses.dataclass(frozen=True)
class SharingConfig:
    """How agents share parameters."""

    scheme: str | tuple[int, ...] = doc(
        "full",
        "none (NoPS), full (FuPS), full+id (FuPS+id), types (by agent type), seps (learned before "
        "training, see the seps section), or a list of groups",
    )


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """The length of training, seeds, and the host loop's cadence."""

    total_steps: int | None = doc(1_000_000, "environment steps per seed (null when total_updates is set)")
    total_updates: int | None = doc(
        None, "training length in updates per seed instead of total_steps (set total_steps to null)"
    )
    seeds: int = doc(2, "independent seeds trained together as one vmapped program")
    seed: int = doc(0, "first seed; seed s uses PRNGKey(seed + s)")
    chunk_updates: int = doc(
        0, "updates per compiled chunk between logs and checkpoints (0: about 20 chunks)"
    )
    log_every: int = doc(
        1,
        "one metrics.csv row per N updates and one at each chunk end: means over the rows' updates, "
        "episode_return over the episodes that ended in them, episodes summed (1: every update)",
    )
    eval_episodes: int = doc(64, "episodes per seed in the final evaluation")
    eval_greedy: bool = doc(False, "evaluate the most likely action instead of sampling")
    eval_every: int = doc(
        0, "evaluate every N updates during training too, at chunk ends (0: only the final evaluation)"
    )
    eval_options: dict[str, Any] = doc(
        {},
        "world options evaluation changes from env.options (e.g. {heldout_maps: true}: coverage on "
        "maps training never saw); the policy must fit the world they make",
    )
    tensorboard: bool = doc(
        False,
        "also log metrics and evaluations to TensorBoard in the run's tensorboard/ ([tensorboard] extra)",
    )
    xla_options: dict[str, Any] = doc(
        {},
        "XLA compiler options of the training program, over the process's XLA_FLAGS (e.g. "
        "{xla_backend_optimization_level: 0, xla_cpu_use_fusion_emitters: false} on the CPU: a short "
        "run compiles about 3x faster, and runs about 3x slower)",
    )

    def __post_init__(self) -> None:
        check(
            (self.total_steps is None) != (self.total_updates is None),
            "train: set exactly one of total_steps and total_updates (the other null), got "
            f"total_steps={self.total_steps}, total_updates={self.total_updates}",
        )
        check(
            self.total_steps is None or self.total_steps >= 1,
            f"train.total_steps must be >= 1, got {self.total_steps}",
        )
        check(
            self.total_updates is None or self.total_updates >= 1,
            f"train.total_updates must be >= 1, got {self.total_updates}",
        )
        check(self.seeds >= 1, f"train.seeds must be >= 1, got {self.seeds}")
        check(self.seed >= 0, f"train.seed must be >= 0, got {self.seed}")
        check(self.chunk_updates >= 0, f"train.chunk_updates must be >= 0, got {self.chunk_updates}")
        check(self.log_every >= 1, f"train.log_every must be >= 1, got {self.log_every}")
        check(self.eval_episodes >= 1, f"train.eval_episodes must be >= 1, got {self.eval_episodes}")
        check(self.eval_every >= 0, f"train.eval_every must be >= 0, got {self.eval_every}")
        for name, value in self.xla_options.items():
            check(
                str(name).startswith("xla_") and isinstance(value, bool | int | float | str),
                f"train.xla_options: {name!r}: {value!r} is not an XLA option; allowed: xla_* names with "
                "a bool, number or string value",
            )


def _default_section(registry: Registry) -> Any:
    return dataclasses.field(
        default_factory=lambda: registry.get(_default_name(registry)).config(),
        metadata={"doc": registry.what, "registry": registry},
    )


def _default_name(registry: Registry) -> str:
    return {"algo.name": "ppo", "network.kind": "mlp"}[registry.key]


@dataclasses.dataclass(frozen=True)
class Config:
    """A whole experiment.

    ``algo`` and ``network`` are registered sections: their dataclass is the config of the
    learner named by ``algo.name`` (:data:`~marlax.registry.LEARNERS`) and of the network kind
    named by ``network.kind`` (:data:`~marlax.registry.NETWORKS`), so each learner and network
    has exactly its own fields and a field of another one is an error.
    """

    env: EnvConfig = dataclasses.field(default_factory=EnvConfig, metadata={"doc": "environment"})
    algo: Any = _default_section(LEARNERS)
    network: Any = _default_section(NETWORKS)
    sharing: SharingConfig = dataclasses.field(default_factory=SharingConfig, metadata={"doc": "sharing"})
    seps: SePSConfig = dataclasses.field(
        default_factory=SePSConfig, metadata={"doc": "selective parameter sharing, sharing.scheme=seps"}
    )
    train: TrainConfig = dataclasses.field(default_factory=TrainConfig, metadata={"doc": "training"})
    curriculum: CurriculumConfig = dataclasses.field(
        default_factory=CurriculumConfig,
        metadata={"doc": "backward curriculum from demonstrations, off unless curriculum.demos is set"},
    )

    def __post_init__(self) -> None:
        for section in (self.algo, self.network):
            check = getattr(section, "check_with", None)
            if check is not None:
                check(self)

    @property
    def sequence_minibatches(self) -> bool:
        """Minibatches are whole rollouts (a recurrent actor trained through time), not steps."""
        return bool(getattr(self.network, "sequence_minibatches", False))

    @property
    def num_updates(self) -> int:
        """Updates per seed: ``train.total_updates``, or ``total_steps // algo.batch_steps`` (env
        steps per update), at least 1."""
        if self.train.total_updates is not None:
            return self.train.total_updates
        return max(1, self.train.total_steps // self.algo.batch_steps)

    @property
    def chunk_updates(self) -> int:
        """Updates per compiled chunk."""
        if self.train.chunk_updates:
            return min(self.train.chunk_updates, self.num_updates)
        return max(1, -(-self.num_updates // 20))


def describe(cls: type = Config, prefix: str = "") -> list[tuple[str, str, str]]:
    """``[(dotted key, default, description)]`` for every leaf field of ``cls``; a registered
    section lists the fields of its default entry (see :func:`sections` for all of them)."""
    rows = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        key = f"{prefix}{f.name}"
        section = _section_class(f, hints[f.name])
        if section is not None:
            rows.extend(describe(section, key + "."))
        else:
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
            rows.append((key, repr(default), f.metadata.get("doc", "")))
    return rows


def sections() -> list[tuple[str, list[tuple[str, str, str]]]]:
    """``[(title, rows)]``: the plain sections, then one per registered learner and network kind,
    each with the :func:`describe` rows of its own fields."""
    out = []
    for f in dataclasses.fields(Config):
        registry = f.metadata.get("registry")
        if registry is None:
            out.append(
                (
                    f"{f.name} ({f.metadata['doc']})",
                    describe(typing.get_type_hints(Config)[f.name], f.name + "."),
                )
            )
            continue
        for name, entry in registry.entries().items():
            title = f"{f.name} when {registry.key}={name}" + (
                f" ({entry.description})" if entry.description else ""
            )
            out.append((title, describe(entry.config, f.name + ".")))
    return out


def _section_class(f: dataclasses.Field, hint: Any) -> type | None:
    if "registry" in f.metadata:
        return type(f.default_factory())  # type: ignore[misc]
    return hint if dataclasses.is_dataclass(hint) else None


def to_dict(config: Any) -> dict[str, Any]:
    """Plain nested dict of a config (tuples become lists) for YAML."""

    def plain(value: Any) -> Any:
        if dataclasses.is_dataclass(value):
            return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
        if isinstance(value, (tuple, list)):
            return [plain(v) for v in value]
        if isinstance(value, Mapping):
            return {k: plain(v) for k, v in value.items()}
        return value

    return plain(config)


def split_setting(text: str, label: str, form: str) -> tuple[str, str]:
    """``"a.b=rest"`` -> ``("a.b", "rest")``; an error names ``label`` (``override``, ``--grid``) and
    the ``form`` it must have otherwise."""
    if "=" not in text:
        raise MarlaxError(f"{label} {text!r} must look like {form}")
    key, raw = text.split("=", 1)
    key = key.strip()
    if not key or any(not part for part in key.split(".")):
        raise MarlaxError(f"{label} {text!r} has an empty key")
    return key, raw


def parse_override(text: str) -> dict[str, Any]:
    """``"a.b=value"`` -> ``{"a": {"b": value}}`` with ``value`` parsed as YAML."""
    key, raw = split_setting(text, "override", "key=value, e.g. algo.lr=3e-4")
    try:
        value = parse_yaml(raw) if raw.strip() else ""
    except yaml.YAMLError:
        value = raw
    if isinstance(value, str) and _looks_numeric(value):
        value = float(value)
    out: dict[str, Any] = {}
    node = out
    parts = key.split(".")
    for part in parts[:-1]:
        node = node.setdefault(part, {})
    node[parts[-1]] = value
    return out


def _looks_numeric(value: str) -> bool:
    try:
        float(value)
    except ValueError:
        return False
    return True


def merge(base: dict[str, Any], extra: Mapping[str, Any]) -> dict[str, Any]:
    """Deep-merge ``extra`` into a copy of ``base``."""
    out = dict(base)
    for key, value in extra.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merge(dict(out[key]), value)
        else:
            out[key] = value
    return out


def from_dict(data: Mapping[str, Any]) -> Config:
    """Build a validated :class:`Config` from nested overrides of the defaults."""
    return apply(Config(), data)
