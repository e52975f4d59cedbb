"""Policies that stand alone: build one for any world, or load a trained one from a run directory.

``make(env, network="mlp", sharing="full", **options)`` returns a
:class:`~marlax.networks.policy.Policy` with pure ``init(key) -> params`` and
``apply(params, obs, mask=None, entities=None, carry=None, state=None)`` giving
the action distribution and logits ``[N, A]``, the values ``[N]`` and the next
recurrent state. ``load(run_dir)`` returns a run's policy and its trained
parameters (one slice per seed, ``[S, ...]``) without building or compiling the
learner: the config comes from ``config.yaml`` and only the ``params`` of the
latest checkpoint are read.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any

import jax

from marlax.envs.core import MultiAgentEnv
from marlax.envs.core import make as make_env
from marlax.errors import MarlaxError
from marlax.networks import policy as policies
from marlax.networks.policy import Policy, PolicyOutput
from marlax.registry import NETWORKS
from marlax.sharing.assignment import Assignment, resolve

CRITICS = ("independent", "centralised")


def make(
    env: MultiAgentEnv | str,
    network: str = "mlp",
    sharing: str | list[int] | Assignment = "full",
    critic: str = "independent",
    **options: Any,
) -> Policy:
    """A policy for ``env`` (a world, or a registered id) with the network kind ``network`` (its
    section's fields as ``options``, e.g. ``actor_hidden=(32,)``), a sharing scheme and a critic
    (``independent``: each agent's observation; ``centralised``: the global state)."""
    if isinstance(env, str):
        env = make_env(env)
    if critic not in CRITICS:
        raise MarlaxError(f"unknown critic {critic!r}; allowed: {', '.join(CRITICS)}")
    entry = NETWORKS.get(network)
    names = {f.name for f in dataclasses.fields(entry.config)} - {"kind"}
    unknown = sorted(set(options) - names)
    if unknown:
        raise MarlaxError(
            f"network {network!r} has no option {unknown[0]!r}; its options: {', '.join(sorted(names))}"
        )
    section = entry.config(**options)
    assignment = sharing if isinstance(sharing, Assignment) else resolve(sharing, env.spec)
    return policies.build(env, section, assignment, centralised=critic == "centralised")


def from_config(config: Any, env: MultiAgentEnv | None = None) -> tuple[Policy, MultiAgentEnv]:
    """The policy an experiment config trains (and its world, built unless given)."""
    env = env or make_env(config.env.id, **config.env.options)
    assignment = resolve(config.sharing.scheme, env.spec)
    centralised = getattr(config.algo, "critic", "independent") == "centralised"
    return policies.build(env, config.network, assignment, centralised=centralised), env


@dataclasses.dataclass
class Loaded:
    """A trained policy: its world, its config, and ``params`` with a leading seed axis ``[S, ...]``."""

    policy: Policy
    params: Any
    env: MultiAgentEnv
    config: Any
    preset: str
    update: int

    def seed(self, index: int) -> Any:
        """The parameters of seed ``index``."""
        return jax.tree_util.tree_map(lambda p: p[index], self.params)


def load(run_dir: str | os.PathLike) -> Loaded:
    """The policy and trained parameters of the latest checkpoint in ``run_dir``."""
    from marlax.experiment.checkpoint import Checkpoints
    from marlax.experiment.rundir import RunDir
    from marlax.experiment.runner import read_config

    run = RunDir(run_dir)
    config, preset = read_config(run)
    policy, env = from_config(config)
    checkpoints = Checkpoints(run.checkpoints)
    try:
        latest = checkpoints.latest()
        if latest is None:
            raise MarlaxError(f"{str(run.path)!r} has no checkpoint yet; run `marlax train {run.path}` first")
        like = jax.eval_shape(policy.init, jax.random.PRNGKey(0))
        params = checkpoints.restore_field(latest, "params", like)
    finally:
        checkpoints.close()
    params = _real_seeds(params, config.train.seeds)
    return Loaded(policy, params, env, config, preset, latest)


def _real_seeds(params: Any, seeds: int) -> Any:
    return jax.tree_util.tree_map(lambda x: x[:seeds], params)


__all__ = ["Loaded", "Policy", "PolicyOutput", "from_config", "load", "make"]
