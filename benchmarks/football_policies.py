"""How three fixed policies fare in the football world's scenarios (``football-v0``).

For each scenario, ``--episodes`` episodes (200 by default) of each policy controlling the
scenario's default agents (every left outfield player), against the right team's built-in AI at
the scenario's difficulty:

* ``random``: uniform over GRF's 19 actions;
* ``builtin``: the built-in AI (``marlax/envs/football/scripted.py``) playing the agents' players
  at skill 1.0, as it plays the left team's other players (GRF's left_team_difficulty);
* ``run_and_shoot``: a simple script: the player on the ball runs at the goal, sprinting, and
  shoots within 0.3 of it; the others run at the ball.

Reported per scenario and policy: the goal rate (share of episodes with a goal scored), the mean
goals conceded, the mean episode length in steps, and the share of episodes ended by each cause
(``scored``, ``conceded``, ``out_of_play``, ``possession_lost``, ``time_limit``); plus the wall
time. Episodes of a scenario are one vmapped program, compiled once for all three policies.

    python benchmarks/football_policies.py
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402

ACADEMY = (
    "academy_empty_goal_close",
    "academy_run_to_score_with_keeper",
    "academy_pass_and_shoot_with_keeper",
    "academy_run_pass_and_shoot_with_keeper",
    "academy_3_vs_1_with_keeper",
    "academy_counterattack_easy",
    "academy_counterattack_hard",
    "academy_5_vs_2_with_keeper",
    "academy_2_vs_3_with_keeper",
)
POLICIES = ("random", "builtin", "run_and_shoot")


def run_and_shoot(env, state):
    """``[N]`` actions of the simple script (``scripted.run_and_shoot``) for the agents' players."""
    import jax.numpy as jnp

    from marlax.envs.football import scripted

    me = jnp.asarray(env.controlled)
    has = state.owner == me
    return scripted.run_and_shoot(state.pos[me], state.ball_pos, has, state.direction[me], state.sprint[me])


def program(env, limit):
    """``(policy index, keys [E]) -> (length, scored, conceded, end cause)`` each ``[E]``: one
    episode per key of the policy ``POLICIES[index]``, vmapped and compiled."""
    import jax
    import jax.numpy as jnp

    from marlax.envs.football import constants as C

    n = env.spec.num_agents

    def episode(policy, key):
        reset_key, key = jax.random.split(key)
        _, state = env.reset(reset_key)

        def act(key, state):
            return jax.lax.switch(
                policy,
                [
                    lambda: jax.random.randint(key, (n,), 0, C.NUM_ACTIONS),
                    lambda: env.agent_script(key, state, 1.0),
                    lambda: run_and_shoot(env, state),
                ],
            )

        def body(carry, key):
            state, alive, length, scored, conceded, cause = carry
            k_act, k_step = jax.random.split(key)
            _, state, _, terminated, truncated, info = env.step(k_step, state, act(k_act, state))
            length = length + alive
            scored = scored + alive * info["goals_scored"]
            conceded = conceded + alive * info["goals_conceded"]
            cause = jnp.where(alive > 0, info["end_cause"], cause)
            alive = alive * (1.0 - (terminated | truncated))
            return (state, alive, length, scored, conceded, cause), None

        zero = jnp.zeros(())
        init = (state, jnp.ones(()), zero, zero, zero, jnp.zeros((), jnp.int32))
        (_, _, length, scored, conceded, cause), _ = jax.lax.scan(body, init, jax.random.split(key, limit))
        return length, scored, conceded, cause

    return jax.jit(jax.vmap(episode, in_axes=(None, 0)))


def summary(length, scored, conceded, cause) -> dict:
    """Goal rate, mean goals conceded, mean length and the share of each end cause, of ``[E]`` arrays."""
    import numpy as np

    from marlax.envs.football import constants as C

    cause = np.asarray(cause)
    return {
        "goal_rate": float((np.asarray(scored) > 0).mean()),
        "conceded_mean": float(np.asarray(conceded).mean()),
        "length_mean": float(np.asarray(length).mean()),
        "end_causes": {c: float((cause == i).mean()) for i, c in enumerate(C.END_CAUSES) if i},
    }


def scenario_row(name: str, episodes: int, seed: int, max_steps: int = 0) -> dict:
    """The three policies' :func:`summary` in ``football-v0``'s scenario ``name``, with timings."""
    import jax
    import jax.numpy as jnp

    import marlax

    options = {"max_steps": max_steps} if max_steps else {}
    env = marlax.make("football-v0", scenario=name, **options)
    run = program(env, env.spec.episode_limit)
    keys = jax.random.split(jax.random.PRNGKey(seed), episodes)
    t0 = time.perf_counter()
    compiled = run.lower(jnp.int32(0), keys).compile()
    row = {
        "agents": env.spec.num_agents,
        "limit": env.spec.episode_limit,
        "compile_s": round(time.perf_counter() - t0, 1),
    }
    for index, policy in enumerate(POLICIES):
        t0 = time.perf_counter()
        row[policy] = summary(*jax.device_get(compiled(jnp.int32(index), keys)))
        row[policy]["run_s"] = round(time.perf_counter() - t0, 2)
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenarios", default=",".join(ACADEMY), help="comma-separated scenario names")
    parser.add_argument("--episodes", type=int, default=200, help="episodes per scenario and policy")
    parser.add_argument("--max-steps", type=int, default=0, help="episode limit; 0: the scenario's")
    parser.add_argument("--seed", type=int, default=0, help="random seed")
    common.add_output_arg(parser)
    args = parser.parse_args()

    start = time.perf_counter()
    results = {}
    for name in common.parse_names(args.scenarios):
        results[name] = row = scenario_row(name, args.episodes, args.seed, args.max_steps)
        print(name, {p: row[p]["goal_rate"] for p in POLICIES}, file=sys.stderr)
    out = {
        "benchmark": "football_policies",
        "episodes": args.episodes,
        "policies": list(POLICIES),
        "scenarios": results,
        "wall_s": round(time.perf_counter() - start, 1),
        "machine": common.machine(),
    }
    common.emit(out, common.result_path("football_policies", parser, args))


if __name__ == "__main__":
    main()
