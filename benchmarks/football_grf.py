"""``football-v0`` beside the real Google Research Football: how close the two play, and how fast.

Closeness: for each scenario (GRF's academy 3 vs 1 with keeper and pass-and-shoot with keeper, the
BMRL paper's, and empty goal close by default; GRF plays about 150 steps a second on two cores, so
600 episodes of a scenario take 5 to 10 minutes), ``--episodes`` episodes (200) of three fixed
policies controlling the left outfield players, in each world:

* ``random``: uniform over GRF's 19 actions;
* ``builtin``: the built-in AI playing the agents' players (marlax's script at skill 1.0; in GRF
  the engine's own AI, its ``builtin_ai`` action);
* ``run_and_shoot``: ``marlax.envs.football.scripted.run_and_shoot``, the same script in both,
  fed by each world's own positions, ball owner and sticky actions.

Reported side by side per scenario and policy: the goal rate, the mean episode length and the share
of episodes ended by each cause (scored, conceded, out of play, possession lost, time limit). GRF's
cause of an episode's end is read from its last raw observation: the score, the steps left, the
ball's owner and the game mode.

Speed, in the same run: ``football-v0`` with uniform random actions, auto-reset, at batch
``--batch`` (4096) in academy 3 vs 1 and in the 11 vs 11 game (the median of ``--repeats``
timings of ``--steps`` steps; one XLA device with the flags ``marlax train`` sets), against GRF's
own loop: ``--workers`` engines (one per core) stepped in parallel by
:class:`marlax.interop.gfootball.GRFBatch` with uniform random actions.

    sh scripts/install_gfootball.sh && python benchmarks/football_grf.py
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
import time
from typing import Any

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402
import football_policies  # noqa: E402

SCENARIOS = (
    "academy_3_vs_1_with_keeper",
    "academy_pass_and_shoot_with_keeper",
    "academy_empty_goal_close",
)
SPEED_SCENARIOS = ("academy_3_vs_1_with_keeper", "11_vs_11_hard_stochastic")


def end_cause(last: dict, limit: int) -> int:
    """Index into ``constants.END_CAUSES`` of why a GRF episode ended, from its last raw observation."""
    from marlax.envs.football import constants as C

    score = list(last["score"])
    if score[0] > 0:
        return C.END_CAUSES.index("scored")
    if score[1] > 0:
        return C.END_CAUSES.index("conceded")
    if int(last["steps_left"]) <= 0:
        return C.END_CAUSES.index("time_limit")
    if int(last["ball_owned_team"]) == 1:
        return C.END_CAUSES.index("possession_lost")
    if int(last["game_mode"]) != C.NORMAL:
        return C.END_CAUSES.index("out_of_play")
    return C.END_CAUSES.index("possession_lost")  # GRF ends academy play when the defence wins the ball


@functools.cache
def _compiled_script() -> Any:
    import jax

    from marlax.envs.football import scripted

    return jax.jit(scripted.run_and_shoot)


def grf_actions(policy: str, raw: list[list[dict]], agents: int, rng: Any) -> Any:
    """``[B, N]`` GRF actions of ``policy`` from each environment's raw observations."""
    import numpy as np

    from marlax.interop import gfootball

    if policy == "random":
        return rng.integers(0, 19, size=(len(raw), agents))
    if policy == "builtin":
        return np.full((len(raw), agents), gfootball.BUILTIN_AI)
    script = _compiled_script()
    out = np.zeros((len(raw), agents), np.int64)
    for b, views in enumerate(raw):
        active = np.asarray([v["active"] for v in views])
        pos = np.asarray(views[0]["left_team"], np.float32)[active]
        owner = views[0]["ball_owned_team"] == 0
        has = owner & (active == views[0]["ball_owned_player"])
        direction, sprint, _ = gfootball.sticky_moves([v["sticky_actions"][:10] for v in views])
        ball = np.asarray(views[0]["ball"], np.float32)
        out[b] = np.asarray(script(pos, ball, has, direction, sprint))
    return out


def grf_side(
    scenario: str, episodes: int, workers: int, seed: int, policies=football_policies.POLICIES
) -> dict:
    """The ``policies``' summaries in GRF, ``episodes`` each, on ``workers`` engines."""
    import numpy as np

    from marlax.envs.football import scenarios
    from marlax.interop import gfootball

    limit = scenarios.get(scenario).limit
    rng = np.random.default_rng(seed)
    row: dict = {}
    with gfootball.GRFBatch(scenario, 0, "scoring", workers, seed=seed) as grf:
        for policy in policies:
            t0, steps = time.perf_counter(), 0
            lengths, scored, conceded, causes = [], [], [], []
            next_seed = seed
            while len(lengths) < episodes:
                grf.reset(range(next_seed, next_seed + workers))
                next_seed += workers
                alive = np.ones(workers, bool)
                length = np.zeros(workers)
                while alive.any():
                    _, _, done = grf.step(grf_actions(policy, grf.raw, grf.agents, rng), alive)
                    steps += int(alive.sum())
                    length += alive
                    for b in np.flatnonzero(alive & done):
                        last = grf.raw[b][0]
                        lengths.append(length[b])
                        scored.append(last["score"][0])
                        conceded.append(last["score"][1])
                        causes.append(end_cause(last, limit))
                    alive &= ~done
            n = episodes
            row[policy] = football_policies.summary(lengths[:n], scored[:n], conceded[:n], causes[:n])
            seconds = time.perf_counter() - t0
            row[policy]["run_s"] = round(seconds, 1)
            row[policy]["steps_per_s"] = round(steps / seconds, 1)
    return row


def grf_speed(scenario: str, workers: int, rounds: int, seed: int) -> dict:
    """GRF's own loop: ``workers`` engines stepped in parallel with uniform random actions for
    ``rounds`` rounds, an ended episode reset at once (its reset timed too, as in training)."""
    import numpy as np

    from marlax.interop import gfootball

    rng = np.random.default_rng(seed)
    with gfootball.GRFBatch(scenario, 0, "scoring", workers, seed=seed) as grf:
        grf.reset(range(workers))
        t0 = time.perf_counter()
        for r in range(rounds):
            _, _, done = grf.step(rng.integers(0, 19, size=(workers, grf.agents)))
            for b in np.flatnonzero(done):
                grf.reset_one(int(b), seed + workers * (r + 1) + int(b))
        seconds = time.perf_counter() - t0
    return {
        "workers": workers,
        "steps": workers * rounds,
        "env_steps_per_s": round(workers * rounds / seconds, 1),
    }


def marlax_speed(scenario: str, batch: int, steps: int, repeats: int) -> dict:
    """``football-v0`` env steps per second with uniform random actions, auto-reset, at ``batch``:
    the median of ``repeats`` timings of ``steps`` steps (each timing continues the last)."""
    import jax
    import jax.numpy as jnp

    import marlax
    from marlax.envs.wrappers import VecEnv

    env = marlax.make("football-v0", scenario=scenario)
    vec = VecEnv(env, batch)
    n = env.spec.num_agents

    def uniform(key, state):
        return jax.random.randint(key, (batch, n), 0, 19, dtype=jnp.int32)

    reset, chunk = common.random_rollout(vec, steps, uniform)
    chunk_fn = jax.jit(chunk, donate_argnums=(0, 1))
    key = jax.random.PRNGKey(0)
    state, obs = jax.jit(reset)(key)
    run = common.repeated(chunk_fn, state, obs, key)
    compile_s = common.timed(run)  # the first call compiles
    times = [common.timed(run) for _ in range(repeats)]
    return {
        "batch": batch,
        "steps": steps,
        "compile_s": round(compile_s, 1),
        "median_s": round(common.median(times), 4),
        "env_steps_per_s": round(batch * steps / common.median(times)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenarios", default=",".join(SCENARIOS), help="comma-separated scenario names")
    parser.add_argument("--episodes", type=int, default=200, help="episodes per scenario, policy and world")
    parser.add_argument("--workers", type=int, default=2, help="GRF engines stepped in parallel")
    parser.add_argument("--batch", type=int, default=4096, help="football-v0's batch for the speed figure")
    parser.add_argument("--steps", type=int, default=100, help="steps per speed timing")
    parser.add_argument("--repeats", type=int, default=5, help="speed timings (the median is reported)")
    parser.add_argument("--grf-rounds", type=int, default=1000, help="rounds of GRF steps for its speed")
    parser.add_argument("--seed", type=int, default=0, help="random seed")
    common.add_output_arg(parser)
    args = parser.parse_args()
    common.force_host_devices(1, marlax_flags=True)  # one device, with the marlax command's XLA flags
    load_start = common.load_average()

    start = time.perf_counter()
    speed = {}  # first, before anything else has warmed or loaded the machine
    for name in SPEED_SCENARIOS:
        ours = marlax_speed(name, args.batch, args.steps, args.repeats)
        theirs = grf_speed(name, args.workers, args.grf_rounds, args.seed)
        ratio = common.ratio(ours["env_steps_per_s"], theirs["env_steps_per_s"])
        speed[name] = {"football_v0": ours, "grf": theirs, "ratio": ratio}
        print(name, "speed:", ours["env_steps_per_s"], "against", theirs["env_steps_per_s"], file=sys.stderr)
    closeness = {}
    for name in common.parse_names(args.scenarios):
        ours = football_policies.scenario_row(name, args.episodes, args.seed)
        theirs = grf_side(name, args.episodes, args.workers, args.seed)
        closeness[name] = {"football_v0": ours, "grf": theirs}
        print(name, {p: (ours[p]["goal_rate"], theirs[p]["goal_rate"]) for p in theirs}, file=sys.stderr)
    out = {
        "benchmark": "football_grf",
        "episodes": args.episodes,
        "workers": args.workers,
        "policies": list(football_policies.POLICIES),
        "closeness": closeness,
        "speed": speed,
        "wall_s": round(time.perf_counter() - start, 1),
        "load_average_start": load_start,
        "load_average_end": common.load_average(),
        "machine": common.machine(),
    }
    common.emit(out, common.result_path("football_grf", parser, args))


if __name__ == "__main__":
    main()
