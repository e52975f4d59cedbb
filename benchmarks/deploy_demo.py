"""The deployed system end to end: ``marlax deploy demo`` with its defaults and with a lossy, late camera.

Runs the demo (XMPP server, arena, tracker, two robot agents and the broker as separate processes on
loopback) for each condition in turn, ``--episodes`` episodes each (bases to goals, stay, back to
bases), with the cached exports of the policy family (trained first when the cache has none), and
records each demo's result: successes, collisions, tasks logged and unresolved, dropped datagrams by
reason, the robots' decision times (positions datagram in, motion command out: median and 99th
percentile over every decision), path length against the straight line, and wall time.

    python benchmarks/deploy_demo.py                 # 20 episodes: defaults, then 20% loss and 50 ms
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402

CONDITIONS = ({"loss": 0.0, "latency_ms": 0.0}, {"loss": 0.2, "latency_ms": 50.0})


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--family", default="maac", help="the policy family: maac or ppo")
    common.add_output_arg(parser)
    args = parser.parse_args(argv)
    path = common.result_path("deploy_demo", parser, args)

    from marlax.deploy import demo, policies

    exports = policies.exported(args.family, log=lambda line: print(line, file=sys.stderr))
    before, ticks = common.load_average(), common.cpu_ticks()
    runs = []
    with tempfile.TemporaryDirectory(prefix="deploy-demo-") as root:
        for n, condition in enumerate(CONDITIONS):
            begin = time.perf_counter()
            result = demo.run(
                episodes=args.episodes,
                family=args.family,
                out=os.path.join(root, f"demo{n}"),
                exports=exports,
                log=lambda line: print(line, file=sys.stderr),
                **condition,
            )
            result["command_wall_s"] = round(time.perf_counter() - begin, 1)
            runs.append(result)
            print(result, file=sys.stderr)
    common.emit(
        {
            "benchmark": "deploy_demo",
            "settings": {"episodes": args.episodes, "family": args.family},
            "machine": common.machine(),
            "load_average_before": before,
            "load_average_after": common.load_average(),
            "cpu_stolen_share": common.stolen_share(ticks),
            "runs": runs,
        },
        path,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
