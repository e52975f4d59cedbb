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
