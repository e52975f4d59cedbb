"""Forward and backward cost per agent-step of every registered network kind, at several team sizes.

Every kind in ``marlax.registry.NETWORKS`` (the built-ins and whatever other modules register) is
built by ``marlax.policy.make(env, network=KIND, sharing="full")`` with its default options for
``simple_spread-v3`` with ``N`` agents (and ``N`` landmarks: ``2 N`` entities) at each ``N`` of
``--agents``; ``--world`` names another world, ``--world-options`` its fixed options and
``--agents-option`` the option that sets ``N`` (football: ``controlled`` players of a scenario whose
entities stay its 22 players and the ball). One timed call is ``jit(value_and_grad)`` of a loss over
the actor's action parameters and the critic's values of a batch of ``B`` steps (``B = max(1,
--agent-steps // N)``, so every size times about the same number of agent-steps), with the world's
observations and entities from ``B`` random resets. The figure is the median seconds of ``--calls``
calls, divided by ``B * N``: microseconds per agent-step. Contenders alternate within each ``N``
(round robin, ``--repeats`` rounds); the first call, compilation included, is untimed and reported
as ``first_call_s``. ``flops_per_agent_step`` is XLA's own count of the compiled call's
floating-point operations (``cost_analysis``) per agent-step, and ``versus_mlp`` sets each kind's
time and count beside the MLP's at the same ``N``: a time ratio near the count ratio is arithmetic,
far above it overhead. A kind that refuses the world (a grid-only kind, say) is listed under
``skipped`` with its one-line reason. ``--variants`` adds contenders with options, each named
``KIND[key=value]`` (the default: the graph kinds with their neighbours capped at 8).

    python benchmarks/networks.py
    python benchmarks/networks.py --world football-v0 --world-options scenario=11_vs_11_hard_stochastic \
        --agents-option controlled --agents 3,10 --kinds mlp,mast --variants ""
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Callable

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402


def parse_options(text: str) -> dict[str, int | float | str]:
    """``"a=1;b=x"`` -> ``{"a": 1, "b": "x"}`` (numbers where they parse)."""
    options: dict[str, int | float | str] = {}
    for assignment in filter(None, text.split(";")):
        key, _, value = assignment.partition("=")
        try:
            options[key] = float(value) if "." in value else int(value)
        except ValueError:
            options[key] = value
    return options


def parse_variants(text: str) -> dict[str, tuple[str, dict[str, int | float | str]]]:
    """``"gnn:neighbours=8"`` -> ``{"gnn[neighbours=8]": ("gnn", {"neighbours": 8})}``, one per item."""
    variants: dict[str, tuple[str, dict[str, int | float | str]]] = {}
    for item in filter(None, text.split(",")):
        kind, _, assignments = item.partition(":")
        options = parse_options(assignments)
        label = ";".join(f"{k}={v}" for k, v in options.items())
        variants[f"{kind}[{label}]"] = (kind, options)
    return variants


def runner(
    kind: str,
    num_agents: int,
    batch: int,
    calls: int,
    options: dict | None = None,
    world: tuple[str, dict, str] = ("simple_spread-v3", {}, "num_agents"),
) -> tuple[Callable[[], None], int, float]:
    """A callable running ``calls`` forward+backward passes of ``kind`` (with network ``options``)
    on ``batch`` steps, the kind's parameter count, and XLA's count of one pass's flops."""
    import jax
    import jax.numpy as jnp

    import marlax
    import marlax.policy

    world_id, world_options, agents_option = world
    env = marlax.make(world_id, **world_options, **{agents_option: num_agents})
    policy = marlax.policy.make(env, network=kind, sharing="full", **(options or {}))
    params = policy.init(jax.random.PRNGKey(0))
    obs, state = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(1), batch))  # [B, N, D]
    entities = jax.vmap(env.entities)(state) if policy.needs_entities else None
    global_state = jax.vmap(env.global_state)(state) if policy.centralised else None

    def loss(p):
        out = policy.apply(p, obs, entities=entities, state=global_state)
        return jnp.sum(jnp.tanh(out.logits)) + jnp.sum(out.value)

    grad = jax.jit(jax.value_and_grad(loss))

    def run() -> None:
        for _ in range(calls):
            jax.block_until_ready(grad(params))

    size = sum(math.prod(x.shape) for x in jax.tree_util.tree_leaves(params))
    cost = grad.lower(params).compile().cost_analysis()
    cost = cost[0] if isinstance(cost, list) else cost
    return run, size, float(cost.get("flops", math.nan))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--kinds", default="all", help="comma-separated network kinds (all: every registered)"
    )
    parser.add_argument(
        "--variants",
        default="gnn:neighbours=8,egnn:neighbours=8,e2gn2:neighbours=8",
        help="extra contenders KIND:key=value;key=value, comma-separated (empty: none)",
    )
    parser.add_argument("--agents", default="3,10,30,100", help="team sizes N")
    parser.add_argument("--world", default="simple_spread-v3", help="the world whose observations are fed")
    parser.add_argument("--world-options", default="", help="the world's fixed options, key=value;key=value")
    parser.add_argument("--agents-option", default="num_agents", help="the world option that sets N")
    parser.add_argument("--agent-steps", type=int, default=600, help="agent-steps per call (B = this // N)")
    parser.add_argument("--calls", type=int, default=3, help="forward+backward calls per timed repeat")
    parser.add_argument("--repeats", type=int, default=5, help="timed repeats per contender (median kept)")
    common.add_output_arg(parser)
    args = parser.parse_args()
    import jax

    jax.config.update("jax_platforms", "cpu")
    from marlax.errors import MarlaxError
    from marlax.registry import NETWORKS

    registered = sorted(NETWORKS.entries())
    kinds = (
        registered if args.kinds == "all" else common.parse_choices(parser, args.kinds, registered, "kinds")
    )
    contenders = {kind: (kind, {}) for kind in kinds} | parse_variants(args.variants)
    kinds = list(contenders)
    world = (args.world, parse_options(args.world_options), args.agents_option)
    load_start, ticks_start = common.load_average(), common.cpu_ticks()
    results: dict[str, dict] = {kind: {} for kind in kinds}
    skipped: dict[str, str] = {}
    for n in common.parse_ints(args.agents):
        batch = max(1, args.agent_steps // n)
        runs: dict[str, Callable[[], None]] = {}
        sizes: dict[str, int] = {}
        flops: dict[str, float] = {}
        first: dict[str, float] = {}
        for kind in kinds:
            if kind in skipped:
                continue
            try:
                base, options = contenders[kind]
                runs[kind], sizes[kind], flops[kind] = runner(base, n, batch, args.calls, options, world)
            except MarlaxError as err:
                skipped[kind] = str(err)
                continue
            first[kind] = round(common.timed(runs[kind]), 3)
        load = common.load_average()
        times = common.round_robin(runs, args.repeats)
        for kind, ts in times.items():
            median = common.median(ts)
            results[kind][str(n)] = {
                "us_per_agent_step": round(1e6 * median / (args.calls * batch * n), 3),
                "median_s": round(median, 5),
                "times_s": [round(t, 5) for t in ts],
                "batch_steps": batch,
                "parameters": sizes[kind],
                "flops_per_agent_step": round(flops[kind] / (batch * n), 1),
                "first_call_s": first[kind],
                "load_average": load,
            }
        print(
            f"N={n}: " + ", ".join(f"{k} {results[k][str(n)]['us_per_agent_step']:.1f} us" for k in times),
            file=sys.stderr,
        )
    results = {kind: v for kind, v in results.items() if kind not in skipped}
    agents = common.parse_ints(args.agents)
    growth = {
        kind: common.ratio(v[str(agents[-1])]["us_per_agent_step"], v[str(agents[0])]["us_per_agent_step"])
        for kind, v in results.items()
        if str(agents[0]) in v and str(agents[-1]) in v
    }
    versus_mlp = {
        kind: {
            n: {
                "time": common.ratio(row["us_per_agent_step"], results["mlp"][n]["us_per_agent_step"]),
                "flops": common.ratio(row["flops_per_agent_step"], results["mlp"][n]["flops_per_agent_step"]),
            }
            for n, row in v.items()
            if n in results.get("mlp", {})
        }
        for kind, v in results.items()
        if kind != "mlp" and "mlp" in results
    }
    result = {
        "benchmark": "networks",
        "unit": "microseconds of one forward and backward pass (actor and critic) per agent-step",
        "settings": {
            "world": (
                "simple_spread-v3 with N agents and N landmarks"
                if args.world == "simple_spread-v3" and not args.world_options
                else f"{args.world} {world[1]} with {args.agents_option}=N"
            ),
            "kinds": kinds,
            "agents": agents,
            "agent_steps": args.agent_steps,
            "calls": args.calls,
            "repeats": args.repeats,
            "sharing": "full",
            "options": "each kind's defaults; KIND[key=value] with those options",
            "variants": args.variants,
        },
        "machine": common.machine(),
        "load_average_start": load_start,
        "load_average_end": common.load_average(),
        "cpu_stolen_share": common.stolen_share(ticks_start),
        "results": results,
        "growth_largest_over_smallest_n": growth,
        "versus_mlp": versus_mlp,
        "skipped": skipped,
        "notes": {
            "growth": f"per-agent-step cost at N={agents[-1]} over N={agents[0]}: 1 is linear in N overall, "
            "N-fold is quadratic (every agent or entity pair)",
            "first_call_s": "the untimed first repeat, compilation included",
            "flops_per_agent_step": "XLA's cost_analysis flops of one forward+backward call, per agent-step",
            "versus_mlp": "time and flops per agent-step over the MLP's at the same N",
            "loss": "sum(tanh(action parameters)) + sum(values), its gradient in every parameter",
        },
    }
    common.emit(result, common.result_path("networks", parser, args))


if __name__ == "__main__":
    main()
