"""A policy trained in marlax's LBF, evaluated in lbforaging's own environment, greedy and sampled.

Trains the preset ``ippo_lbf_8x8_2p_3f`` (one seed, ``--total-steps``), then
plays ``--episodes`` episodes of lbforaging's ``Foraging-8x8-2p-3f-v3`` (its
observations, its valid actions as the mask, its step) with the trained
policy twice: taking the most likely action, and sampling. It separates what
the policy does from what marlax's world does: if greedy play is worse than
sampled play in the reference too, the gap belongs to the policy (ties that
argmax repeats every step), not to the world.

    python benchmarks/lbf_reference_eval.py
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402

PRESET = "ippo_lbf_8x8_2p_3f"
REFERENCE = "Foraging-8x8-2p-3f-v3"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--total-steps", type=int, default=400_000, help="env steps to train")
    parser.add_argument("--episodes", type=int, default=40, help="reference episodes per mode")
    common.add_output_arg(parser)
    args = parser.parse_args()
    import gymnasium as gym
    import jax
    import jax.numpy as jnp
    import lbforaging  # noqa: F401  (registers the reference's ids)
    import numpy as np

    from marlax.experiment import runner

    load_start = common.load_average()
    config, _ = runner.resolve(PRESET, [f"train.total_steps={args.total_steps}"], seeds=1)
    compiled = runner.compile_learner(config)
    state = compiled.start(runner.seed_keys(config, slots=compiled.slots))
    done, chunk = 0, compiled.learner.chunk_updates
    while done < config.num_updates:
        length = min(chunk, config.num_updates - done)
        state, metrics = compiled.chunk(state, np.int32(length))
        done += length
    train_return = float(np.nanmean(np.asarray(metrics["episode_return"])[:, :length]))
    policy = compiled.learner.policy
    actor = jax.tree_util.tree_map(lambda x: x[0], state.params)["actor"]
    # Policy.act carries a recurrent actor's state from step to step (feed-forward: an empty one).
    act = jax.jit(
        lambda key, obs, mask, carry, first, greedy: policy.act(actor, key, obs, mask, carry, first, greedy),
        static_argnums=5,
    )

    env = gym.make(REFERENCE, disable_env_checker=True)
    results = {}
    for mode in ("greedy", "sample"):
        returns = []
        for episode in range(args.episodes):
            obs, _ = env.reset(seed=episode)
            total, terminated, truncated, t = 0.0, False, False, 0
            carry = policy.initial_carry()
            while not (terminated or truncated):
                valid = env.unwrapped._valid_actions  # {player: [Action]}
                mask = np.zeros((len(obs), 6), bool)
                for i, player in enumerate(env.unwrapped.players):
                    mask[i, [a.value for a in valid[player]]] = True
                o = jnp.asarray(np.stack(obs), jnp.float32)
                key = jax.random.PRNGKey(1000 * episode + t)
                action, carry = act(key, o, mask, carry, jnp.asarray(t == 0), mode == "greedy")
                obs, reward, terminated, truncated, _ = env.step(tuple(int(a) for a in np.asarray(action)))
                total += float(np.sum(reward))
                t += 1
            returns.append(total)
        results[mode] = {"mean_return": round(float(np.mean(returns)), 4), "episodes": len(returns)}
        print(f"{mode}: reference-env return {results[mode]['mean_return']:.3f}", file=sys.stderr)
    common.emit(
        {
            "benchmark": "lbf_reference_eval",
            "preset": PRESET,
            "reference": REFERENCE,
            "total_steps": config.num_updates * config.algo.batch_steps,
            "final_training_return": round(train_return, 4),
            "reference_env": results,
            "machine": common.machine(),
            "load_average_start": load_start,
            "load_average_end": common.load_average(),
        },
        common.result_path("lbf_reference_eval", parser, args),
    )


if __name__ == "__main__":
    main()
