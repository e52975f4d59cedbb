"""Policies that stand alone: build one for any world, or load a trained one from a run directory.

``make(env, network="mlp", sharing="full", **options)`` returns a
:class:`~marlax.networks.policy.Policy` with pure ``init(key) -> params`` and
``apply(params, obs, mask=None, entities=None, carry=None, state=None)`` giving
the action distribution and logits ``[N, A]``, the values ``[N]`` and the next
recurrent state. ``load(run_dir)`` returns a run's policy and its trained
parameters (one slice per seed, ``[S, ...]``) without building or compiling the
learner: the config comes from ``config.yaml`` and only the ``params`` of the
latest checkpoint are read.

This module is the public face of two layers: building a policy lives with the
networks (:mod:`marlax.networks.policy`, which the learners use) and reading a run
lives with the experiments (:mod:`marlax.experiment.trained`); it sits above both
(``docs/architecture.md``, layers).
"""

from __future__ import annotations

from marlax.experiment.trained import Loaded, load, run_assignment
from marlax.networks.policy import CRITICS, Policy, PolicyOutput, from_config, make

__all__ = ["CRITICS", "Loaded", "Policy", "PolicyOutput", "from_config", "load", "make", "run_assignment"]
