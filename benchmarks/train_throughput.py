"""Training time of IPPO on simple_spread: marlax against JaxMARL's IPPO, in one run, one device each.

Contenders, trained in turn in every round (``--repeats`` rounds, medians
reported), each at JaxMARL's IPPO baseline settings (16 envs x 128 steps per
update, 4 epochs x 4 minibatches, 64x64 tanh actor and critic, parameters
shared by the agents, lr 2.5e-4 annealed, gamma 0.99, GAE lambda 0.95, clip
0.2, entropy 0.01, value 0.5, gradient norm 0.5, 1M env steps per seed):

* ``marlax``: the preset ``ippo_spread`` built through the library API as
  ``marlax train`` builds it (``runner.resolve`` -> ``runner.build_compiled``
  -> ``init`` and the chunk loop), for each seed count in ``--seeds`` (1 by
  default) on ``--devices`` XLA host devices (1 by default), with the XLA
  flags ``marlax train`` sets (``marlax.hostflags``);
* ``jaxmarl_ippo``: JaxMARL's own ``MPE_simple_spread_v3`` trained by the
  PureJaxRL-style IPPO of ``jaxmarl_ippo.py`` (the whole run one jitted
  program), one seed, on the same device in the same process. It runs only
  when ``--devices`` is 1, so its figures compare one device with one device;
* ``marlax`` on ``--extra-devices`` devices (2 by default, 0: none): every
  round also runs this script in a child process with ``--devices N --seeds
  <--extra-seeds> --reference none`` (seed counts 1 and 2 by default: one seed
  data-parallel over the devices, and two seeds one per device as ``marlax
  train`` runs them). These are their own figures, not part of the one-device
  comparison; the device count is fixed when JAX starts, hence the child.

Per contender: the compile time (marlax: the update chunk,
``chunk.lower(state, active).compile()``, one program for every chunk, plus
``init`` with its compilation, ``init_s_with_compile``; JaxMARL: the whole
training program, ``jit(train).lower(key).compile()``), the wall time of
training after compilation (fresh initial state every round, the same compiled
program), env steps per second, and the final training return: the return
(summed over agents) of the episodes that ended in the last ``--last-updates``
updates. marlax's trained policy is also evaluated (``runner.evaluate``,
sampled actions) beside uniform random actions.

``--load`` trains each one-device marlax seed count once more while
``--load-procs`` background processes keep cores busy with numpy matmuls
(bounded in time and killed at the end), and reports the slowdown.

    python benchmarks/train_throughput.py
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402


def train_loop(fn, state, lengths):
    """Run the compiled chunk for each length in turn; returns ``(state, episode_return [S, U], seconds)``."""
    import jax
    import numpy as np

    returns = []
    start = time.perf_counter()
    for length in lengths:
        state, metrics = fn(state, np.int32(length))
        returns.append(np.asarray(jax.device_get(metrics["episode_return"]))[:, :length])
    jax.block_until_ready(state)
    return state, np.concatenate(returns, axis=1), time.perf_counter() - start


def timed_round(run) -> dict:
    """``run()`` (which returns its train seconds) with the load and stolen share around it."""
    load, ticks = common.load_average(), common.cpu_ticks()
    train_s = run()
    return {
        "train_s": round(train_s, 3),
        "load_average": load,
        "cpu_stolen_share": common.stolen_share(ticks),
    }


def summarise(rounds: list[dict]) -> dict:
    """Medians over the rounds, with every round's figures beside them."""
    return {
        "train_s": round(common.median([r["train_s"] for r in rounds]), 3),
        "train_s_rounds": [r["train_s"] for r in rounds],
        "load_average_rounds": [r["load_average"] for r in rounds],
        "cpu_stolen_share_rounds": [r["cpu_stolen_share"] for r in rounds],
    }


class Marlax:
    """marlax's learner for one seed count, compiled once, trained afresh each round."""

    def __init__(self, args: argparse.Namespace, seeds: int):
        import jax
        import numpy as np

        from marlax.experiment import runner

        self.args, self.seeds = args, seeds
        overrides = [f"train.total_steps={args.total_steps}", *args.set]
        self.config, self.preset = runner.resolve(args.preset, overrides, seeds=seeds)
        self.compiled = runner.build_compiled(self.config)
        self.keys = runner.seed_keys(self.config, slots=self.compiled.slots)  # one key per seed slot
        start = time.perf_counter()
        self.state = jax.block_until_ready(self.compiled.start(self.keys))
        self.init_s = time.perf_counter() - start

        chunk = self.compiled.learner.chunk_updates
        self.lengths = [chunk] * (self.config.num_updates // chunk)
        if self.config.num_updates % chunk:
            self.lengths.append(self.config.num_updates % chunk)
        start = time.perf_counter()
        self.fn = self.compiled.chunk.lower(self.state, np.int32(chunk)).compile()  # also the last chunk
        self.compile_s = time.perf_counter() - start
        self.rounds: list[dict] = []

    def fresh_state(self):
        import jax

        state, self.state = self.state, None  # the first round trains the state built above
        return state if state is not None else jax.block_until_ready(self.compiled.start(self.keys))

    def run_round(self) -> dict:
        state = self.fresh_state()

        def run() -> float:
            self.final_state, self.returns, seconds = train_loop(self.fn, state, self.lengths)
            return seconds

        entry = timed_round(run)
        self.rounds.append(entry)
        return entry

    def result(self) -> dict:
        import jax
        import numpy as np

        from marlax.experiment import runner

        config, compiled, args, seeds = self.config, self.compiled, self.args, self.seeds
        env_steps = config.num_updates * config.algo.batch_steps * seeds
        last = self.returns[:seeds, -args.last_updates :]
        per_seed = [float(np.nanmean(r)) if np.isfinite(r).any() else math.nan for r in last]
        sharding = compiled.sharding
        entry = {
            "contender": "marlax",
            "seeds": seeds,
            "devices": len(jax.devices()),
            "seed_slots": compiled.slots,
            "devices_used": 1 if sharding is None else len(sharding.device_set),
            "updates": config.num_updates,
            "chunk_updates": compiled.learner.chunk_updates,
            "env_steps_per_seed": config.num_updates * config.algo.batch_steps,
            "env_steps_total": env_steps,
            "compile_s": round(self.compile_s, 3),
            "init_s_with_compile": round(self.init_s, 3),
            "before_first_update_s": round(self.compile_s + self.init_s, 3),
            **summarise(self.rounds),
        }
        entry["env_steps_per_s"] = round(env_steps / entry["train_s"], 1)
        entry["env_steps_per_s_all_slots"] = round(env_steps / seeds * compiled.slots / entry["train_s"], 1)
        entry["final_train_return_mean"] = round(float(np.nanmean(per_seed)), 4)
        entry["final_train_return_per_seed"] = [round(x, 4) for x in per_seed]
        entry["preset"] = self.preset
        if args.eval_episodes > 0:
            start = time.perf_counter()
            mode = "greedy" if config.train.eval_greedy else "sample"
            params = runner.real_seeds(config, self.final_state.params)
            trained = runner.evaluate(config, compiled.learner, params, args.eval_episodes, mode)
            random = runner.evaluate(config, compiled.learner, params, args.eval_episodes, "random")
            entry.update(
                eval_mode=mode,
                eval_episodes_per_seed=args.eval_episodes,
                eval_return_mean=round(float(trained["return"].mean()), 4),
                eval_return_per_seed=[round(float(x), 4) for x in trained["return"].mean(axis=1)],
                random_return_mean=round(float(random["return"].mean()), 4),
                eval_s_with_compile=round(time.perf_counter() - start, 3),
            )
        if args.load:
            state = jax.block_until_ready(compiled.start(self.keys))
            with common.BusyLoad(args.load_procs, limit_s=3 * entry["train_s"] + 60):
                loaded_avg = common.load_average()
                _, _, loaded_s = train_loop(self.fn, state, self.lengths)
            entry["under_load"] = {
                "busy_processes": args.load_procs,
                "train_s": round(loaded_s, 3),
                "env_steps_per_s": round(env_steps / loaded_s, 1),
                "slowdown": common.ratio(loaded_s, entry["train_s"]),
                "load_average_at_start": loaded_avg,
                "load_average_at_end": common.load_average(),
            }
        return entry


class JaxmarlIPPO:
    """The PureJaxRL-style IPPO on JaxMARL's environment, compiled once, run afresh each round."""

    def __init__(self, args: argparse.Namespace):
        import jax
        import jaxmarl_ippo

        self.args = args
        self.settings = jaxmarl_ippo.Settings(total_steps=args.total_steps)
        self.key = jax.random.PRNGKey(args.jaxmarl_seed)
        start = time.perf_counter()
        self.fn = jax.jit(jaxmarl_ippo.make_train(self.settings)).lower(self.key).compile()
        self.compile_s = time.perf_counter() - start
        self.rounds: list[dict] = []

    def run_round(self) -> dict:
        import jax

        def run() -> float:
            start = time.perf_counter()
            _, metrics = jax.block_until_ready(self.fn(self.key))
            seconds = time.perf_counter() - start
            self.returns = jax.device_get(metrics["episode_return"])
            return seconds

        entry = timed_round(run)
        self.rounds.append(entry)
        return entry

    def result(self) -> dict:
        import dataclasses

        import jax
        import numpy as np

        s = self.settings
        entry = {
            "contender": "jaxmarl_ippo",
            "seeds": 1,
            "devices": 1,
            "env": f"jaxmarl {common.versions()['jaxmarl']} make({s.env_name!r}) in MPELogWrapper",
            "updates": s.num_updates,
            "env_steps_per_seed": s.env_steps,
            "env_steps_total": s.env_steps,
            "compile_s": round(self.compile_s, 3),
            "before_first_update_s": round(self.compile_s, 3),
            **summarise(self.rounds),
        }
        entry["env_steps_per_s"] = round(s.env_steps / entry["train_s"], 1)
        last = np.asarray(self.returns)[-self.args.last_updates :]
        entry["final_train_return_mean"] = round(float(np.nanmean(last)), 4)
        entry["settings"] = dataclasses.asdict(s)
        entry["jax_device"] = str(jax.devices()[0])
        return entry


def child_round(args: argparse.Namespace, evaluate: bool) -> dict:
    """One round of marlax on ``--extra-devices`` devices, in a child process; its JSON."""
    with tempfile.TemporaryDirectory() as folder:
        out = os.path.join(folder, "child.json")
        cmd = [
            sys.executable,
            os.path.abspath(__file__),
            *("--devices", str(args.extra_devices), "--seeds", args.extra_seeds),
            *("--reference", "none", "--extra-devices", "0", "--repeats", "1"),
            *("--total-steps", str(args.total_steps), "--preset", args.preset),
            *("--last-updates", str(args.last_updates)),
            *("--eval-episodes", str(args.eval_episodes if evaluate else 0)),
            *("--json-out", out),
        ]
        for item in args.set:
            cmd += ["--set", item]
        start = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        with open(out) as f:
            data = json.load(f)
    data["wall_s"] = round(time.perf_counter() - start, 3)
    return data


def merge_child_rounds(children: list[dict]) -> list[dict]:
    """Per seed count: the last round's entry (the one evaluated) with medians over all rounds."""
    merged = []
    for i, last in enumerate(children[-1]["results"]["marlax"]):
        rounds = [c["results"]["marlax"][i] for c in children]
        entry = dict(last)
        entry["compile_s_rounds"] = [r["compile_s"] for r in rounds]
        entry["compile_s"] = round(common.median(entry["compile_s_rounds"]), 3)
        entry["init_s_with_compile"] = round(common.median([r["init_s_with_compile"] for r in rounds]), 3)
        entry["before_first_update_s"] = round(entry["compile_s"] + entry["init_s_with_compile"], 3)
        entry["train_s_rounds"] = [r["train_s"] for r in rounds]
        entry["load_average_rounds"] = [r["load_average_rounds"][0] for r in rounds]
        entry["cpu_stolen_share_rounds"] = [r["cpu_stolen_share_rounds"][0] for r in rounds]
        entry["train_s"] = round(common.median(entry["train_s_rounds"]), 3)
        entry["env_steps_per_s"] = round(entry["env_steps_total"] / entry["train_s"], 1)
        all_slots = entry["env_steps_total"] / entry["seeds"] * entry["seed_slots"]
        entry["env_steps_per_s_all_slots"] = round(all_slots / entry["train_s"], 1)
        entry["child_process"] = True
        merged.append(entry)
    return merged


def ratios_of(marlax: list[dict], jaxmarl: dict | None) -> dict:
    out = {}
    by_key = {(e["devices"], e["seeds"]): e for e in marlax}
    one = by_key.get((1, 1))
    if jaxmarl is not None and one is not None:
        out["jaxmarl_ippo/marlax train_s, 1 device, 1 seed"] = common.ratio(
            jaxmarl["train_s"], one["train_s"]
        )
        out["jaxmarl_ippo/marlax before_first_update_s, 1 device"] = common.ratio(
            jaxmarl["before_first_update_s"], one["before_first_update_s"]
        )
    for (devices, seeds), e in sorted(by_key.items()):
        base = by_key.get((devices, 1))
        if seeds != 1 and base is not None:
            out[f"train_s {seeds} seeds/1 seed, {devices} devices"] = common.ratio(
                e["train_s"], base["train_s"]
            )
        if devices != 1 and seeds == 1 and one is not None:
            out[f"marlax train_s 1 device/{devices} devices, 1 seed"] = common.ratio(
                one["train_s"], e["train_s"]
            )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", default="1", help="comma-separated marlax seed counts (each vmapped)")
    parser.add_argument("--total-steps", type=int, default=1_000_000, help="env steps per seed")
    parser.add_argument("--devices", type=int, default=1, help="XLA host devices for marlax in this process")
    parser.add_argument(
        "--reference",
        default="jaxmarl",
        choices=("jaxmarl", "none"),
        help="also train JaxMARL's IPPO (jaxmarl_ippo.py; needs --devices 1)",
    )
    parser.add_argument("--jaxmarl-seed", type=int, default=0, help="PRNG seed of the JaxMARL IPPO run")
    parser.add_argument(
        "--repeats", type=int, default=3, help="rounds; every contender trains once per round"
    )
    parser.add_argument(
        "--extra-devices",
        type=int,
        default=2,
        help="each round also trains marlax on this many devices in a child process (0: no)",
    )
    parser.add_argument("--extra-seeds", default="1,2", help="seed counts for --extra-devices")
    parser.add_argument("--preset", default="ippo_spread", help="marlax preset")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="extra marlax config override (repeatable), e.g. --set algo.lr=3e-4",
    )
    parser.add_argument("--last-updates", type=int, default=10, help="updates averaged for the final return")
    parser.add_argument(
        "--eval-episodes", type=int, default=64, help="marlax evaluation episodes per seed (0: none)"
    )
    parser.add_argument("--load", action="store_true", help="also train under background CPU load")
    parser.add_argument("--load-procs", type=int, default=1, help="busy processes for --load")
    common.add_output_arg(parser)
    args = parser.parse_args()
    if args.reference == "jaxmarl" and args.devices != 1:
        parser.error("the JaxMARL IPPO is compared on one device: use --devices 1 or --reference none")
    if args.repeats < 1:
        parser.error("--repeats must be at least 1")
    common.force_host_devices(args.devices, marlax_flags=True)
    import jax

    jax.config.update("jax_platforms", "cpu")
    load_start, ticks_start = common.load_average(), common.cpu_ticks()
    marlax = [Marlax(args, seeds) for seeds in common.parse_ints(args.seeds)]
    reference = JaxmarlIPPO(args) if args.reference == "jaxmarl" else None
    children = []
    for round_ in range(args.repeats):
        for m in marlax:
            r = m.run_round()
            print(f"round {round_}: marlax {m.seeds} seeds: train {r['train_s']:.1f}s", file=sys.stderr)
        if reference is not None:
            r = reference.run_round()
            print(f"round {round_}: jaxmarl_ippo: train {r['train_s']:.1f}s", file=sys.stderr)
        if args.extra_devices > 0:
            child = child_round(args, evaluate=round_ == args.repeats - 1)
            children.append(child)
            times = ", ".join(f"{e['seeds']} seeds {e['train_s']:.1f}s" for e in child["results"]["marlax"])
            print(f"round {round_}: marlax on {args.extra_devices} devices: {times}", file=sys.stderr)
    marlax_results = [m.result() for m in marlax]
    if children:
        marlax_results += merge_child_rounds(children)
    jaxmarl_result = reference.result() if reference is not None else None
    for e in marlax_results + ([jaxmarl_result] if jaxmarl_result else []):
        print(
            f"{e['contender']} {e['devices']} device(s) {e['seeds']} seed(s): compile "
            f"{e['before_first_update_s']:.1f}s, train {e['train_s']:.1f}s, "
            f"return {e['final_train_return_mean']:.2f}",
            file=sys.stderr,
        )
    result = {
        "benchmark": "train_throughput",
        "task": "IPPO, full parameter sharing, simple_spread 3 agents (JaxMARL baseline settings)",
        "settings": {
            "seeds": common.parse_ints(args.seeds),
            "total_steps": args.total_steps,
            "devices": args.devices,
            "reference": args.reference,
            "jaxmarl_seed": args.jaxmarl_seed,
            "repeats": args.repeats,
            "extra_devices": args.extra_devices,
            "extra_seeds": common.parse_ints(args.extra_seeds) if args.extra_devices else [],
            "preset": args.preset,
            "overrides": args.set,
            "last_updates": args.last_updates,
            "eval_episodes": args.eval_episodes,
            "load": args.load,
            "load_procs": args.load_procs if args.load else 0,
        },
        "machine": common.machine(),
        "load_average_start": load_start,
        "load_average_end": common.load_average(),
        "cpu_stolen_share": common.stolen_share(ticks_start),
        "results": {"marlax": marlax_results, "jaxmarl_ippo": jaxmarl_result},
        "extra_devices_machine": children[-1]["machine"] if children else None,
        "ratios": ratios_of(marlax_results, jaxmarl_result),
        "notes": {
            "train_s": "median over the rounds of the wall time of training after compilation (host loop "
            "included); *_rounds lists every round; the contenders train in turn within a round",
            "before_first_update_s": "marlax: chunk compile_s + init_s_with_compile; jaxmarl_ippo: the "
            "compilation of its whole training program",
            "final_train_return_mean": "return summed over agents, mean over the episodes that ended in "
            "the last updates (the same quantity for both contenders)",
            "seed_slots": "seed slots the runner trains (padding slots are discarded); devices_used: "
            "the devices its placement spans",
            "cpu_stolen_share": "share of the machine's CPU time the hypervisor gave to other guests "
            "(from /proc/stat); high values mean a slowed run",
        },
    }
    common.emit(result, common.result_path("train_throughput", parser, args))


if __name__ == "__main__":
    main()
