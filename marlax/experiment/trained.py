"""A trained policy read back from a run directory, without its learner (:func:`marlax.policy.load`).

The config comes from ``config.yaml``, the assignment from the config (or, for
``sharing.scheme=seps``, from the run's ``seps.json``), and only the ``params`` of
the latest checkpoint are read.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any

import jax

from marlax.envs.core import MultiAgentEnv
from marlax.envs.core import make as make_env
from marlax.errors import MarlaxError
from marlax.networks.policy import Policy, from_config
from marlax.sharing import seps
from marlax.sharing.assignment import Assignment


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
    env = make_env(config.env.id, **config.env.options)
    policy, env = from_config(config, env, run_assignment(run, config, env))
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


def run_assignment(run: Any, config: Any, env: MultiAgentEnv) -> Assignment | None:
    """The assignment a run trained with when its scheme is decided by a stage of the run
    (``seps``: the groups in its ``seps.json``), else None (the config's scheme resolves)."""
    if config.sharing.scheme != "seps":
        return None
    record = run.read_json(seps.RESULT)
    if not record:
        raise MarlaxError(f"{str(run.path)!r} uses sharing.scheme=seps but has no {seps.RESULT}")
    return Assignment(seps.groups_of(record, env.spec.num_agents))


def _real_seeds(params: Any, seeds: int) -> Any:
    return jax.tree_util.tree_map(lambda x: x[:seeds], params)


__all__ = ["Loaded", "load", "run_assignment"]
