"""``marlax demos record``: demonstrations of a world by its script or by a trained run."""

from __future__ import annotations

import os
from typing import Any

import jax
import yaml

from marlax.curriculum import demos
from marlax.envs.core import make, registered
from marlax.errors import MarlaxError, suggest
from marlax.experiment import presets
from marlax.experiment.config import split_setting


def world_of(target: str, options: list[str] | None = None) -> tuple[str, dict[str, Any]]:
    """``(env id, options)`` of a registered world id or a preset's world, with ``--option k=v``
    (values parsed as YAML) over them."""
    if target in registered():
        env_id, base = target, {}
    elif target in presets.available():
        env = presets.load(target).get("env", {})
        env_id, base = env.get("id", "simple_spread-v3"), dict(env.get("options", {}))
    else:
        names = [*registered(), *presets.available()]
        raise MarlaxError(f"{target!r} is neither an environment id nor a preset{suggest(target, names)}")
    for text in options or []:
        key, raw = split_setting(text, "--option", "key=value, e.g. num_food=2")
        try:
            base[key] = yaml.safe_load(raw) if raw.strip() else ""
        except yaml.YAMLError:
            base[key] = raw
    return env_id, base


def record(
    target: str,
    by: str,
    episodes: int,
    out: str,
    options: list[str] | None = None,
    seed: int = 0,
    greedy: bool = False,
    seed_index: int = 0,
) -> dict[str, Any]:
    """Record ``episodes`` episodes of ``target``'s world played by its script (``by="script"``)
    or by the run directory ``by``, into ``out``; returns a summary."""
    if episodes < 1:
        raise MarlaxError(f"--episodes must be at least 1, got {episodes}")
    folder = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(folder):
        raise MarlaxError(f"cannot write {out!r}: folder {folder!r} does not exist")
    env_id, env_options = world_of(target, options)
    if by == "script":
        env = make(env_id, **env_options)
        actor = demos.script_actor(env)
    elif os.path.isdir(by):
        from marlax.experiment.trained import load

        loaded = load(by)
        if loaded.config.env.id != env_id or (options and loaded.config.env.options != env_options):
            raise MarlaxError(
                f"run {by!r} trained in {loaded.config.env.id} {loaded.config.env.options}, not in {env_id} "
                f"{env_options}; name its world"
            )
        env_options = dict(loaded.config.env.options)
        if not 0 <= seed_index < loaded.config.train.seeds:
            raise MarlaxError(
                f"--seed-index {seed_index} is out of range; the run has {loaded.config.train.seeds} seeds"
            )
        env = loaded.env
        actor = demos.policy_actor(env, loaded.policy, loaded.seed(seed_index), greedy, f"run:{by}")
    else:
        raise MarlaxError(f"--by must be 'script' or a run directory, got {by!r}")
    recorded = demos.record(env, actor, episodes, jax.random.PRNGKey(seed), env_id, env_options)
    path = demos.save(recorded, out)
    return {
        "out": str(path),
        "env": env_id,
        "options": env_options,
        "by": recorded.by,
        "episodes": recorded.num_episodes,
        "mean_length": float(recorded.length.mean()),
        "reached_goal": float((recorded.final_distance <= env.goal_tolerance).mean()),
    }
