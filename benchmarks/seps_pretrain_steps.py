"""The fewest pre-training environment steps with which SePS recovers every preset's colours.

For each SePS preset (``ia2c_bps*``, ``crware_*``, ``lbf_levels_*``), the pre-training stage runs with
``seps.data=random`` (the default) and K chosen automatically, for ``--seeds`` seeds
in one vmapped program, on a doubling ladder of ``seps.pretrain_steps`` from
``--start``; the first rung where every seed's grouping has adjusted Rand index 1.0
against the world's agent types is the preset's answer. A preset that reaches
``--max-steps`` without it is reported as not recovered, with its best rung.

    python benchmarks/seps_pretrain_steps.py
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402


def presets() -> list[str]:
    from marlax.experiment.presets import available

    return sorted(p for p in available() if p.startswith(("ia2c_bps", "crware_", "lbf_levels_")))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=5, help="seeds per rung (one vmapped program)")
    parser.add_argument("--start", type=int, default=500, help="first rung of pre-training env steps")
    parser.add_argument("--max-steps", type=int, default=64_000, help="last rung tried")
    parser.add_argument("--presets", default="", help="comma-separated presets (default: every SePS preset)")
    common.add_output_arg(parser)
    args = parser.parse_args()

    from marlax.envs.core import make
    from marlax.experiment import runner, seps

    names = common.parse_names(args.presets) if args.presets else presets()
    start_load = common.load_average()
    results = {}
    for name in names:
        ladder = []
        steps = args.start
        found = None
        while steps <= args.max_steps:
            overrides = ["sharing.scheme=seps", f"seps.pretrain_steps={steps}"]
            config, _ = runner.resolve(name, overrides, args.seeds)
            env = make(config.env.id, **config.env.options)
            begin = time.perf_counter()
            record = seps.stage(config, env, log=lambda _: None)
            aris = [r["ari"] for r in record["seeds"]]
            ladder.append(
                {
                    "pretrain_steps": record["env_steps_per_seed"],
                    "ari_per_seed": [round(a, 4) for a in aris],
                    "k_per_seed": [r["k"] for r in record["seeds"]],
                    "recovered_seeds": sum(a == 1.0 for a in aris),
                    "seconds": round(time.perf_counter() - begin, 2),
                }
            )
            print(name, ladder[-1], file=sys.stderr)
            if all(a == 1.0 for a in aris):
                found = record["env_steps_per_seed"]
                break
            steps *= 2
        results[name] = {
            "env": config.env.id,
            "options": config.env.options,
            "agents": env.spec.num_agents,
            "groups": len(set(env.spec.agent_types)),
            "smallest_recovering_steps": found,
            "ladder": ladder,
        }
    result = {
        "benchmark": "seps_pretrain_steps",
        "settings": vars(args),
        "machine": common.machine(),
        "load_average_before": start_load,
        "load_average_after": common.load_average(),
        "presets": results,
    }
    common.emit(result, common.result_path("seps_pretrain_steps", parser, args))


if __name__ == "__main__":
    main()
