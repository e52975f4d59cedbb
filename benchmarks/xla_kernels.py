"""XLA:CPU's YNNPACK library fusions: the same programs timed under three settings.

XLA:CPU can hand reductions, elementwise chains and dots to the YNNPACK library
(``--xla_cpu_experimental_ynn_fusion_type``); ``marlax.hostflags.configure`` keeps it for single
dots only. This benchmark times XLA's default, no YNNPACK fusions and marlax's setting, each in a
fresh process (XLA reads its flags once per process) at the marlax command's LLVM level and one
host device:

* ``football_3v1`` / ``football_11v11``: ``football-v0`` (academy 3 vs 1 with keeper, the 11 vs
  11 hard match), uniform random actions, auto-reset, ``--batch`` copies, ``--steps`` steps per
  timing in one ``lax.scan``: env steps per second;
* ``spread``: ``simple_spread-v3`` (3 agents) the same way;
* ``mlp`` / ``mast``: forward and backward of the MLP and MAST policies of ``benchmarks/networks.py``
  on 3-agent spread: microseconds per agent-step.

Settings alternate within each round (``--rounds``); each figure is the median over rounds of the
child's median over ``--repeats`` timings.

    python benchmarks/xla_kernels.py
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402

SETTINGS = {"xla_default": None, "no_ynnpack": "", "marlax": "individual_dot"}  # hostflags library_fusions
WORKLOADS = ("football_3v1", "football_11v11", "spread", "mlp", "mast")
SCENARIOS = {"football_3v1": "academy_3_vs_1_with_keeper", "football_11v11": "11_vs_11_hard_stochastic"}


def env_rate(env_id: str, options: dict, batch: int, steps: int, repeats: int) -> dict:
    """Env steps per second of ``env_id`` under uniform random actions (``common.random_rollout``)."""
    import jax
    import jax.numpy as jnp

    import marlax
    from marlax.envs.wrappers import VecEnv

    env = marlax.make(env_id, **options)
    vec = VecEnv(env, batch)
    n, actions = env.spec.num_agents, env.spec.action_spaces[0].n

    def uniform(key, state):
        return jax.random.randint(key, (batch, n), 0, actions, dtype=jnp.int32)

    reset, chunk = common.random_rollout(vec, steps, uniform)
    state, obs = jax.jit(reset)(jax.random.PRNGKey(0))
    run = common.repeated(jax.jit(chunk, donate_argnums=(0, 1)), state, obs, jax.random.PRNGKey(1))
    compile_s = common.timed(run)
    median = common.median([common.timed(run) for _ in range(repeats)])
    return {"env_steps_per_s": round(batch * steps / median), "compile_s": round(compile_s, 2)}


def network_cost(kind: str, agent_steps: int, calls: int, repeats: int) -> dict:
    """Microseconds per agent-step of ``kind``'s forward and backward on 3-agent spread."""
    from networks import runner

    batch = agent_steps // 3
    run, _ = runner(kind, 3, batch, calls)
    compile_s = common.timed(run)
    median = common.median([common.timed(run) for _ in range(repeats)])
    return {
        "us_per_agent_step": round(1e6 * median / (calls * batch * 3), 3),
        "compile_s": round(compile_s, 2),
    }


def child(args: argparse.Namespace, workloads: list[str]) -> None:
    from marlax import hostflags

    hostflags.configure(1, library_fusions=SETTINGS[args.child])
    out = {}
    for name in workloads:
        if name in SCENARIOS:
            out[name] = env_rate(
                "football-v0", {"scenario": SCENARIOS[name]}, args.batch, args.steps, args.repeats
            )
        elif name == "spread":
            out[name] = env_rate("simple_spread-v3", {}, args.batch, args.steps, args.repeats)
        else:
            out[name] = network_cost(name, args.agent_steps, args.calls, args.repeats)
    print(json.dumps(out))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--batch", type=int, default=4096, help="world copies")
    parser.add_argument("--steps", type=int, default=50, help="steps per timing")
    parser.add_argument("--agent-steps", type=int, default=3000, help="agent-steps per network call")
    parser.add_argument("--calls", type=int, default=5, help="network calls per timing")
    parser.add_argument("--repeats", type=int, default=5, help="timings per child (median kept)")
    parser.add_argument("--rounds", type=int, default=2, help="rounds of both settings (median kept)")
    parser.add_argument("--workloads", default=",".join(WORKLOADS), help="comma-separated subset")
    parser.add_argument("--child", choices=sorted(SETTINGS), help=argparse.SUPPRESS)
    common.add_output_arg(parser)
    args = parser.parse_args()
    workloads = common.parse_choices(parser, args.workloads, WORKLOADS, "workloads")
    if args.child:
        child(args, workloads)
        return

    load_start = common.load_average()
    started = time.perf_counter()
    passed = [
        f"--{k.replace('_', '-')}={','.join(v) if isinstance(v, list) else v}"
        for k, v in vars(args).items()
        if k not in ("json_out", "child")
    ]
    rounds: dict[str, list[dict]] = {name: [] for name in SETTINGS}
    for r in range(args.rounds):
        for setting in SETTINGS:
            env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
            cmd = [sys.executable, os.path.abspath(__file__), *passed, "--child", setting]
            done = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
            rounds[setting].append(json.loads(done.stdout.strip().splitlines()[-1]))
            print(f"round {r} {setting}: {rounds[setting][-1]}", file=sys.stderr)

    results = {}
    for setting, runs in rounds.items():
        results[setting] = {}
        for name in workloads:
            metric = "us_per_agent_step" if name in ("mlp", "mast") else "env_steps_per_s"
            values = [run[name][metric] for run in runs]
            results[setting][name] = {
                metric: common.median(values),
                "rounds": values,
                "compile_s": common.median([run[name]["compile_s"] for run in runs]),
            }
    speedup = {}  # each setting against XLA's default
    for setting in SETTINGS:
        speedup[setting] = {}
        for name in workloads:
            new, old = results[setting][name], results["xla_default"][name]
            if "env_steps_per_s" in new:
                speedup[setting][name] = common.ratio(new["env_steps_per_s"], old["env_steps_per_s"])
            else:
                speedup[setting][name] = common.ratio(old["us_per_agent_step"], new["us_per_agent_step"])
    common.emit(
        {
            "benchmark": "xla_kernels",
            "batch": args.batch,
            "steps": args.steps,
            "agent_steps": args.agent_steps,
            "rounds": args.rounds,
            "settings": {
                name: "XLA's default" if v is None else f"ynn_fusion_type={v!r}"
                for name, v in SETTINGS.items()
            },
            "results": results,
            "speedup": speedup,
            "seconds": round(time.perf_counter() - started, 1),
            "load_average_start": load_start,
            "load_average_end": common.load_average(),
            "machine": common.machine(),
        },
        common.result_path("xla_kernels", parser, args),
    )


if __name__ == "__main__":
    main()
