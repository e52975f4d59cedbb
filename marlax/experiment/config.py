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
from typing import Any, Literal

import yaml

from marlax.envs.core import coerce
from marlax.errors import MarlaxError, suggest


def doc(default: Any, text: str) -> Any:
    """A dataclass field with a default and a one-line description."""
    if isinstance(default, (dict, list)):
        return dataclasses.field(default_factory=lambda: type(default)(default), metadata={"doc": text})
    return dataclasses.field(default=default, metadata={"doc": text})


def _check(condition: bool, message: str) -> None:
    if not condition:
        raise MarlaxError(message)


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """Which world to train in."""

    id: str = doc("simple_spread-v3", "registered environment id (see `marlax envs`)")
    options: dict[str, Any] = doc({}, "options passed to marlax.make, e.g. {num_agents: 3}")


@dataclasses.dataclass(frozen=True)
class AlgoConfig:
    """The on-policy learner (A2C or PPO) and its hyperparameters."""

    name: Literal["ppo", "a2c"] = doc("ppo", "learner: ppo (clipped surrogate, GAE) or a2c (n-step returns)")
    critic: Literal["independent", "centralised"] = doc(
        "independent", "critic input: each agent's observation (IPPO/IA2C) or the global state (MAPPO/MAA2C)"
    )
    num_envs: int = doc(16, "parallel environments per seed")
    num_steps: int = doc(128, "steps per environment per update (the n of A2C's n-step returns)")
    lr: float = doc(2.5e-4, "Adam learning rate")
    adam_eps: float = doc(1e-5, "Adam epsilon")
    anneal_lr: bool = doc(True, "anneal the learning rate linearly to zero over training")
    gamma: float = doc(0.99, "discount factor")
    gae_lambda: float = doc(0.95, "GAE lambda (PPO); A2C uses n-step returns, i.e. lambda = 1")
    clip_eps: float = doc(0.2, "PPO ratio clipping epsilon (also clips the value update)")
    ent_coef: float = doc(0.01, "entropy bonus coefficient")
    vf_coef: float = doc(0.5, "value loss coefficient")
    max_grad_norm: float = doc(0.5, "global gradient-norm clip")
    update_epochs: int = doc(4, "PPO epochs over each batch (A2C: 1)")
    num_minibatches: int = doc(4, "PPO minibatches per epoch (A2C: 1)")
    normalize_advantages: bool = doc(True, "standardise advantages within each minibatch (PPO)")
    normalize_values: bool = doc(False, "learn values of running-normalised returns (MAPPO's value norm)")

    def __post_init__(self) -> None:
        _check(self.num_envs >= 1, f"algo.num_envs must be >= 1, got {self.num_envs}")
        _check(self.num_steps >= 1, f"algo.num_steps must be >= 1, got {self.num_steps}")
        _check(self.lr > 0, f"algo.lr must be > 0, got {self.lr}")
        _check(self.adam_eps > 0, f"algo.adam_eps must be > 0, got {self.adam_eps}")
        _check(0.0 <= self.gamma <= 1.0, f"algo.gamma must be in [0, 1], got {self.gamma}")
        _check(0.0 <= self.gae_lambda <= 1.0, f"algo.gae_lambda must be in [0, 1], got {self.gae_lambda}")
        _check(self.clip_eps > 0, f"algo.clip_eps must be > 0, got {self.clip_eps}")
        _check(self.ent_coef >= 0, f"algo.ent_coef must be >= 0, got {self.ent_coef}")
        _check(self.vf_coef >= 0, f"algo.vf_coef must be >= 0, got {self.vf_coef}")
        _check(self.max_grad_norm > 0, f"algo.max_grad_norm must be > 0, got {self.max_grad_norm}")
        _check(self.update_epochs >= 1, f"algo.update_epochs must be >= 1, got {self.update_epochs}")
        _check(self.num_minibatches >= 1, f"algo.num_minibatches must be >= 1, got {self.num_minibatches}")
        _check(
            (self.num_envs * self.num_steps) % self.num_minibatches == 0,
            f"algo.num_envs * algo.num_steps ({self.num_envs * self.num_steps}) must be divisible by "
            f"algo.num_minibatches ({self.num_minibatches})",
        )

    @property
    def batch_steps(self) -> int:
        """Environment steps collected per update (``num_envs * num_steps``)."""
        return self.num_envs * self.num_steps


@dataclasses.dataclass(frozen=True)
class NetworkConfig:
    """Actor and critic networks."""

    actor_hidden: tuple[int, ...] = doc((64, 64), "actor MLP hidden widths")
    critic_hidden: tuple[int, ...] = doc((64, 64), "critic MLP hidden widths")
    activation: Literal["tanh", "relu"] = doc("tanh", "hidden activation")
    actor_gru: int = doc(0, "GRU width after the actor's MLP, reset at episode starts (0: feed-forward)")
    gru_bptt: bool = doc(
        True,
        "recurrent actor: back-propagate through whole rollouts (false: train each step from the state "
        "the rollout stored, gradients cut at one step; much cheaper)",
    )

    def __post_init__(self) -> None:
        _check(self.actor_gru >= 0, f"network.actor_gru must be >= 0, got {self.actor_gru}")
        for name in ("actor_hidden", "critic_hidden"):
            widths = getattr(self, name)
            _check(
                len(widths) >= 1 and min(widths) >= 1, f"network.{name} needs positive widths, got {widths}"
            )


@dataclasses.dataclass(frozen=True)
class SharingConfig:
    """How agents share parameters."""

    scheme: str | tuple[int, ...] = doc(
        "full", "none (NoPS), full (FuPS), full+id (FuPS+id), types (by agent type), or a list of groups"
    )


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """The length of training, seeds, and the host loop's cadence."""

    total_steps: int = doc(1_000_000, "environment steps per seed")
    seeds: int = doc(2, "independent seeds trained together as one vmapped program")
    seed: int = doc(0, "first seed; seed s uses PRNGKey(seed + s)")
    chunk_updates: int = doc(
        0, "updates per compiled chunk between logs and checkpoints (0: about 20 chunks)"
    )
    eval_episodes: int = doc(64, "episodes per seed in the final evaluation")
    eval_greedy: bool = doc(False, "evaluate the most likely action instead of sampling")

    def __post_init__(self) -> None:
        _check(self.total_steps >= 1, f"train.total_steps must be >= 1, got {self.total_steps}")
        _check(self.seeds >= 1, f"train.seeds must be >= 1, got {self.seeds}")
        _check(self.seed >= 0, f"train.seed must be >= 0, got {self.seed}")
        _check(self.chunk_updates >= 0, f"train.chunk_updates must be >= 0, got {self.chunk_updates}")
        _check(self.eval_episodes >= 1, f"train.eval_episodes must be >= 1, got {self.eval_episodes}")


@dataclasses.dataclass(frozen=True)
class Config:
    """A whole experiment."""

    env: EnvConfig = dataclasses.field(default_factory=EnvConfig, metadata={"doc": "environment"})
    algo: AlgoConfig = dataclasses.field(default_factory=AlgoConfig, metadata={"doc": "learner"})
    network: NetworkConfig = dataclasses.field(default_factory=NetworkConfig, metadata={"doc": "networks"})
    sharing: SharingConfig = dataclasses.field(default_factory=SharingConfig, metadata={"doc": "sharing"})
    train: TrainConfig = dataclasses.field(default_factory=TrainConfig, metadata={"doc": "training"})

    def __post_init__(self) -> None:
        algo = self.algo
        minibatches = 1 if algo.name == "a2c" else algo.num_minibatches
        _check(
            not (self.network.actor_gru and self.network.gru_bptt) or algo.num_envs % minibatches == 0,
            f"a recurrent actor (network.actor_gru) learns from whole rollouts: algo.num_envs "
            f"({algo.num_envs}) must be divisible by algo.num_minibatches ({minibatches})",
        )

    @property
    def sequence_minibatches(self) -> bool:
        """Minibatches are whole rollouts (a recurrent actor trained through time), not steps."""
        return bool(self.network.actor_gru) and self.network.gru_bptt

    @property
    def num_updates(self) -> int:
        """Updates per seed: ``total_steps // (num_envs * num_steps)``, at least 1."""
        return max(1, self.train.total_steps // self.algo.batch_steps)

    @property
    def chunk_updates(self) -> int:
        """Updates per compiled chunk."""
        if self.train.chunk_updates:
            return min(self.train.chunk_updates, self.num_updates)
        return max(1, -(-self.num_updates // 20))


def describe(cls: type = Config, prefix: str = "") -> list[tuple[str, str, str]]:
    """``[(dotted key, default, description)]`` for every leaf field."""
    rows = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        key = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(hints[f.name]):
            rows.extend(describe(hints[f.name], key + "."))
        else:
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
            rows.append((key, repr(default), f.metadata.get("doc", "")))
    return rows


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


def apply(config: Any, updates: Mapping[str, Any], where: str = "") -> Any:
    """A copy of ``config`` with nested ``updates`` applied and validated."""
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


def parse_override(text: str) -> dict[str, Any]:
    """``"a.b=value"`` -> ``{"a": {"b": value}}`` with ``value`` parsed as YAML."""
    if "=" not in text:
        raise MarlaxError(f"override {text!r} must look like key=value, e.g. algo.lr=3e-4")
    key, raw = text.split("=", 1)
    key = key.strip()
    if not key or any(not part for part in key.split(".")):
        raise MarlaxError(f"override {text!r} has an empty key")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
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
