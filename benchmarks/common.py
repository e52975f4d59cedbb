"""Shared pieces of the benchmark scripts: machine facts, load, timing, JSON output.

Nothing here imports jax, so a script can set ``XLA_FLAGS`` before its first
jax import (the host device count is fixed when jax starts).

Results go to ``benchmarks/results/`` by default (:func:`add_output_arg`,
:func:`result_path`): ``<script>.json`` for a run with the script's default
settings, which is what the README's tables are generated from
(``readme_tables.py``), and ``<script>--<changed settings>.json`` otherwise, so
a shortened run never replaces the figures the README quotes.
"""

from __future__ import annotations

import argparse
import datetime
import importlib.metadata
import json
import os
import platform
import re
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from typing import Any

RESULTS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results")
REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

PACKAGES = (
    "marlax",
    "jax",
    "jaxlib",
    "flax",
    "optax",
    "numpy",
    "torch",
    "vmas",
    "benchmarl",
    "jaxmarl",
    "mpe2",
    "pettingzoo",
    "lbforaging",
    "rware",
    "gymnasium",
)


def force_host_devices(count: int, marlax_flags: bool = False) -> None:
    """Ask XLA for ``count`` CPU devices (0: one per core, with ``marlax_flags``); must run before
    jax is imported.

    ``marlax_flags``: the settings ``marlax train`` runs with (``marlax.hostflags``),
    for benchmarks that measure training as the command runs it.
    """
    if "jax" in sys.modules:
        raise RuntimeError("force_host_devices must run before jax is imported")
    if count <= 0 and not marlax_flags:
        raise ValueError("force_host_devices: count 0 (one per core) needs marlax_flags=True")
    flags = [
        f for f in os.environ.get("XLA_FLAGS", "").split() if "xla_force_host_platform_device_count" not in f
    ]
    if count > 1:
        flags.append(f"--xla_force_host_platform_device_count={count}")
    os.environ["XLA_FLAGS"] = " ".join(flags)
    if marlax_flags:
        from marlax import hostflags  # imports jax, which reads XLA_FLAGS only when first used

        hostflags.configure(count if count > 0 else None)


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def load_average() -> list[float]:
    """The 1, 5 and 15 minute load averages (what ``uptime`` prints)."""
    return [round(x, 2) for x in os.getloadavg()]


def cpu_ticks() -> tuple[int, int] | None:
    """``(stolen, total)`` CPU ticks of the whole machine so far (Linux ``/proc/stat``), or None.

    On a virtual machine the hypervisor may run other guests on these cores; the
    stolen share of a measurement says how much of its wall time was not ours.
    """
    try:
        with open("/proc/stat") as f:
            fields = [int(x) for x in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    return (fields[7] if len(fields) > 7 else 0), sum(fields[:8])


def stolen_share(start: tuple[int, int] | None) -> float | None:
    """Share of the CPU time since ``start`` (from :func:`cpu_ticks`) the hypervisor took."""
    end = cpu_ticks()
    if start is None or end is None or end[1] == start[1]:
        return None
    return round((end[0] - start[0]) / (end[1] - start[1]), 3)


def versions() -> dict[str, str | None]:
    out: dict[str, str | None] = {}
    for name in PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    return out


def git_state() -> dict[str, Any] | None:
    """The checked-out commit and whether tracked files differ from it (None outside a checkout)."""
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=REPO_ROOT, capture_output=True, text=True, timeout=10
        )
        changed = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=REPO_ROOT,
            capture_output=True,
            text=True,
            timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    if commit.returncode != 0:
        return None
    return {"commit": commit.stdout.strip(), "modified": bool(changed.stdout.strip())}


def machine() -> dict[str, Any]:
    """Facts about the machine and the software the figures depend on."""
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    info: dict[str, Any] = {
        "measured_at": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "git": git_state(),
        "cpu": cpu_model(),
        "logical_cores": os.cpu_count(),
        "usable_cores": usable,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "versions": versions(),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
    }
    if "jax" in sys.modules:
        import jax

        info["jax_devices"] = [str(d) for d in jax.devices()]
    return info


def timed(fn: Callable[[], Any]) -> float:
    """Seconds taken by ``fn()`` (which must block until its work is done)."""
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def round_robin(runs: dict[str, Callable[[], Any]], repeats: int) -> dict[str, list[float]]:
    """Time each callable ``repeats`` times, alternating between them every round.

    Alternating spreads slow spells of a shared machine over every contender
    instead of charging them to whichever one happened to run then.
    """
    times: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(repeats):
        for name, fn in runs.items():
            times[name].append(timed(fn))
    return times


def median(values: list[float]) -> float:
    return statistics.median(values)


def ratio(a: float | None, b: float | None) -> float | None:
    if a is None or b is None or b == 0:
        return None
    return round(a / b, 3)


def parse_ints(text: str) -> list[int]:
    return [int(x) for x in text.split(",") if x.strip()]


def parse_names(text: str) -> list[str]:
    return [x.strip() for x in text.split(",") if x.strip()]


def parse_choices(parser: argparse.ArgumentParser, text: str, allowed: Any, what: str) -> list[str]:
    """The comma-separated names of ``text``; an argparse error names any not in ``allowed``."""
    names = parse_names(text)
    unknown = sorted(set(names) - set(allowed))
    if unknown:
        parser.error(f"unknown {what} {unknown}; allowed: {', '.join(allowed)}")
    return names


def add_output_arg(parser: argparse.ArgumentParser) -> None:
    """``--json-out``: where the JSON goes (default: :func:`result_path`; ``-``: stdout only)."""
    parser.add_argument(
        "--json-out",
        default=None,
        metavar="FILE",
        help="write the JSON here (default: benchmarks/results/<script>.json for the default settings, "
        "else a name listing the changed settings; '-': print only)",
    )


def result_path(name: str, parser: argparse.ArgumentParser, args: argparse.Namespace) -> str | None:
    """Where a run's JSON goes: ``args.json_out`` if given (``-``: nowhere), else
    ``benchmarks/results/<name>.json`` when every setting is the parser's default, else
    ``benchmarks/results/<name>--<setting>=<value>...json`` naming the settings that differ."""
    if args.json_out == "-":
        return None
    if args.json_out:
        return args.json_out
    changed = []
    for dest, value in vars(args).items():  # in the order the options were added
        if dest == "json_out":
            continue
        if value != parser.get_default(dest):
            text = ",".join(map(str, value)) if isinstance(value, list) else str(value)
            name_ = dest.replace("_", "-")
            changed.append(name_ if isinstance(value, bool) else f"{name_}={text}")
    suffix = re.sub(r"[^A-Za-z0-9_.,=+-]+", "_", "--".join(changed))
    return os.path.join(RESULTS_DIR, f"{name}--{suffix}.json" if suffix else f"{name}.json")


def emit(result: dict[str, Any], path: str | None) -> None:
    """Print ``result`` as JSON and, when ``path`` is given, write it there too, atomically (a
    temporary file in the same folder, then renamed over the target)."""
    text = json.dumps(result, indent=2, sort_keys=False)
    print(text)
    if path:
        folder = os.path.dirname(os.path.abspath(path))
        os.makedirs(folder, exist_ok=True)
        tmp = os.path.join(folder, f".{os.path.basename(path)}.{os.getpid()}.tmp")
        try:
            with open(tmp, "w") as f:
                f.write(text + "\n")
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)
        print(f"wrote {path}", file=sys.stderr)


class BusyLoad:
    """Background processes that each keep one core busy with numpy matmuls.

    Each process stops by itself after ``limit_s`` seconds and is killed when
    the context exits, so a crashed benchmark leaves nothing running.
    """

    CODE = (
        "import os, time\n"
        "os.environ['OPENBLAS_NUM_THREADS'] = '1'; os.environ['OMP_NUM_THREADS'] = '1'\n"
        "import numpy as np\n"
        "a = np.random.default_rng(0).standard_normal((256, 256))\n"
        "end = time.monotonic() + float({limit})\n"
        "while time.monotonic() < end:\n"
        "    a = np.tanh(a @ a)\n"
    )

    def __init__(self, processes: int, limit_s: float):
        self.processes = processes
        self.limit_s = limit_s
        self.procs: list[subprocess.Popen] = []

    def __enter__(self) -> BusyLoad:
        env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
        for _ in range(self.processes):
            self.procs.append(
                subprocess.Popen(
                    [sys.executable, "-c", self.CODE.format(limit=self.limit_s)],
                    env=env,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
            )
        time.sleep(0.5)  # let the processes start before timing begins
        return self

    def __exit__(self, *exc: Any) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                proc.kill()
            proc.wait()
        self.procs = []


def random_rollout(vec: Any, steps: int, sample_actions: Callable[[Any, Any], Any]) -> tuple[Any, Any]:
    """``(reset, chunk)`` for timing a marlax ``VecEnv`` under random actions.

    ``reset(key) -> (state, obs)``; ``chunk(state, obs, key) -> (state, obs, key, total reward)`` runs
    ``steps`` steps in one ``lax.scan`` with ``sample_actions(key, state) -> actions [B, N]``.
    """
    import jax
    import jax.numpy as jnp

    def reset(key):
        obs, state = vec.reset(key)
        return state, obs

    def chunk(state, obs, key):
        def body(carry, _):
            state, obs, key, total = carry
            key, act_key, step_key = jax.random.split(key, 3)
            obs, state, reward, _, _, _ = vec.step(step_key, state, sample_actions(act_key, state))
            return (state, obs, key, total + reward.sum()), None

        (state, obs, key, total), _ = jax.lax.scan(body, (state, obs, key, jnp.zeros(())), None, length=steps)
        return state, obs, key, total

    return reset, chunk


def repeated(chunk_fn: Any, state: Any, obs: Any, key: Any) -> Any:
    """A callable advancing ``chunk_fn(state, obs, key)`` one chunk per call and waiting for it.

    ``chunk_fn`` returns ``(state, obs, key, total)``; the carry is kept between calls so every
    timed call does fresh work.
    """
    import jax

    carry = [state, obs, key]

    def run() -> None:
        new_state, new_obs, new_key, total = chunk_fn(*carry)
        carry[:] = [new_state, new_obs, new_key]
        jax.block_until_ready(total)

    return run
