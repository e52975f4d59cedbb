"""A tiny, fast-compiling training config shared by the experiment tests."""

TINY = [
    "algo.num_envs=4",
    "algo.num_steps=16",
    "algo.update_epochs=2",
    "algo.num_minibatches=2",
    "network.actor_hidden=[16]",
    "network.critic_hidden=[16]",
    "train.total_steps=384",
    "train.chunk_updates=2",
    "train.eval_episodes=4",
]

PPO_ONLY = ("algo.update_epochs", "algo.num_minibatches", "algo.gae_lambda", "algo.clip_eps")


def tiny(*overrides: str) -> list[str]:
    """:data:`TINY` plus ``overrides``, without the PPO-only fields when they choose another learner."""
    other = any(o.startswith("algo.name=") and o != "algo.name=ppo" for o in overrides)
    base = [o for o in TINY if not (other and o.startswith(PPO_ONLY))]
    return base + list(overrides)
