"""Learners. ``make(config, env)`` builds the trainer named by ``config.algo.name``."""

from marlax.algos.actor_critic import RunnerState, Trainer, make

__all__ = ["RunnerState", "Trainer", "make"]
