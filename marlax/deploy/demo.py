"""``marlax deploy demo``: the whole deployed system on loopback, as separate processes.

1. The outbound and return policies of a family are trained, or taken from the cache of an earlier
   demo (:mod:`marlax.deploy.policies`), and exported.
2. A run folder gets a loopback fleet file with a random fleet key and passwords.
3. A private Prosody starts (or ``--xmpp HOST:PORT`` joins an existing server), then the arena,
   the tracker, one agent per robot and the broker, each its own ``python -m`` process.
4. The broker runs the episodes (both robots to their goals, stay, both back to their bases) and
   exits when every task has an outcome; the rest are stopped with SIGTERM.
5. The task log, the arena's ground-truth trajectories and the agents' event lines are read back
   into ``result.json`` (success, collisions, path length against the straight line, dropped
   datagrams by reason) and a figure of simulated against emulated trajectories
   (``trajectories.png``, the paper's Figures 5 and 6).

Episodes follow one another without a reset: a robot starts each outbound task where its last
return ended, as on the real arena. An episode succeeds when all four of its tasks end ``done``
and the arena saw no collision between its first request and its last outcome.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from marlax.deploy import fleet as fleet_file
from marlax.deploy import tasklog, xmpp
from marlax.errors import MarlaxError

# A robot crosses the 1 m arena in a second (a Sphero's pace) and decides 20 times a second, so a
# 10 px move (25 ms) ends before the next decision.
SPEED_PX_S = 400.0
CONTROL_HZ = 20.0
STOP_TIMEOUT_S = 10.0
START_TIMEOUT_S = 60.0


class Processes:
    """Child processes of the demo, each logging to its own file; all ended on :meth:`close`."""

    def __init__(self, folder: Path, config: list[str], joined: list[str]):
        self.folder, self.config, self.joined = folder, config, joined
        self.children: dict[str, subprocess.Popen] = {}

    def start_broker(self, *args: str) -> subprocess.Popen:
        """The broker, with ``args`` (``--episodes N`` or ``--tasks FILE``)."""
        return self.start("broker", "marlax.deploy.broker", *self.config, *args, *self.joined)

    def start(self, name: str, module: str, *args: str) -> subprocess.Popen:
        out = open(self.folder / f"{name}.log", "wb")  # noqa: SIM115 (the child keeps it)
        proc = subprocess.Popen(
            [sys.executable, "-m", module, *args],
            stdout=out,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        out.close()
        self.children[name] = proc
        return proc

    def wait_line(self, name: str, text: str, timeout_s: float = START_TIMEOUT_S) -> None:
        """Wait until ``name``'s log has a line containing ``text`` (its "listening" line)."""
        deadline = time.monotonic() + timeout_s
        path = self.folder / f"{name}.log"
        while time.monotonic() < deadline:
            if path.exists() and text in path.read_text(errors="replace"):
                return
            if self.children[name].poll() is not None:
                break
            time.sleep(0.05)
        tail = path.read_text(errors="replace").strip().splitlines()[-3:] if path.exists() else []
        raise MarlaxError(f"deploy demo: {name} did not start: {' | '.join(tail) or 'no output'}")

    def close(self) -> None:
        for proc in self.children.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + STOP_TIMEOUT_S
        for proc in self.children.values():
            try:
                proc.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def demo_fleet(
    folder: Path,
    exports: dict[str, Path],
    loss: float = 0.0,
    latency_ms: float = 0.0,
    seed: int = 0,
    **sections,
) -> Path:
    """Write the demo's loopback fleet file (free ports, random key and passwords) into ``folder``."""
    arena = {"loss": loss, "latency_ms": latency_ms, "seed": seed, "speed_px_s": SPEED_PX_S}
    return fleet_file.write_demo_fleet(
        folder,
        models={model: str(Path(p).resolve()) for model, p in exports.items()},
        arena={**arena, **sections.pop("arena", {})},
        safety={"control_hz": CONTROL_HZ, **sections.pop("safety", {})},
        **sections,
    )


@contextmanager
def system(
    path: Path, xmpp_address: str | None = None, log: Callable[[str], None] = print
) -> Iterator[tuple[Processes, fleet_file.Fleet]]:
    """The XMPP server (unless ``xmpp_address`` joins one), arena, tracker and robot agents of the
    fleet file ``path``, each its own process, started and ready; all ended on leaving."""
    folder = Path(path).parent
    fleet = xmpp.with_xmpp(fleet_file.load(path), xmpp_address)
    config = ["--config", str(path)]
    joined = [] if xmpp_address is None else ["--xmpp", xmpp_address]
    with ExitStack() as stack:
        if xmpp_address is None:
            server = xmpp.ProsodyServer.for_fleet(fleet, folder=folder / "prosody")
            stack.callback(server.stop)
            server.start()
            log(f"xmpp: prosody on {server.host}:{server.port}")
        procs = Processes(folder, config, joined)
        stack.callback(procs.close)
        procs.start("arena", "marlax.deploy.arena", *config)
        procs.start("tracker", "marlax.deploy.tracker", *config)
        procs.wait_line("arena", "arena:")
        procs.wait_line("tracker", "tracker:")
        for robot in fleet.robots:
            procs.start(robot.name, "marlax.deploy.robot_agent", *config, "--name", robot.name, *joined)
        for robot in fleet.robots:
            procs.wait_line(robot.name, "robot_agent:")
        yield procs, fleet


def run(
    episodes: int = 20,
    loss: float = 0.0,
    latency_ms: float = 0.0,
    family: str = "maac",
    out: str | None = None,
    xmpp_address: str | None = None,
    retrain: bool = False,
    log: Callable[[str], None] = print,
    seed: int = 0,
    timeout_s: float | None = None,
    exports: dict[str, Path] | None = None,
) -> dict[str, Any]:
    """Run the demo (see the module docstring); the result that ``result.json`` holds.

    ``exports`` (``{model: export folder}``) skips the policy family's training and cache.
    """
    from marlax.deploy import policies

    if not 0.0 <= loss < 1.0:
        raise MarlaxError(f"deploy demo: --loss must be in [0, 1), got {loss:g}")
    if latency_ms < 0:
        raise MarlaxError(f"deploy demo: --latency-ms must be >= 0, got {latency_ms:g}")
    policies.presets_of(family)
    folder = Path(out or os.path.join("runs", f"deploy-demo-{time.strftime('%Y%m%d-%H%M%S')}"))
    if (folder / "fleet.yaml").exists():
        raise MarlaxError(f"deploy demo: {str(folder)!r} already holds a demo; choose another --out")
    exports = exports or policies.exported(family, retrain=retrain, log=log)
    path = demo_fleet(folder, exports, loss, latency_ms, seed)
    started = time.monotonic()
    with system(path, xmpp_address, log) as (procs, fleet):
        log(f"running {episodes} episodes (loss {loss:g}, latency {latency_ms:g} ms)")
        broker = procs.start_broker("--episodes", str(episodes))
        limit = timeout_s or episodes * 2 * (fleet.broker.task_timeout_s + fleet.broker.stay_s) + 60
        try:
            broker.wait(limit)
        except subprocess.TimeoutExpired:
            log(f"the broker did not finish within {limit:g} s; stopping the system")
    result = summarise(folder, fleet, episodes)
    wall_s = round(time.monotonic() - started, 1)
    result.update({"loss": loss, "latency_ms": latency_ms, "family": family, "wall_s": wall_s})
    figure(folder, exports, result)
    write_json(folder / "result.json", result)
    return result


def write_json(path: Path, data: Any) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    os.replace(tmp, path)


def json_lines(path: Path) -> list[dict[str, Any]]:
    """The JSON objects of a log's lines, skipping lines that are not JSON (other output)."""
    if not path.exists():
        return []
    out = []
    for line in path.read_text(errors="replace").splitlines():
        line = line.strip()
        if line.startswith("{"):
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                continue
    return out


def episode_spans(records: list[dict[str, Any]], model: str | None = None) -> dict[int, tuple[float, float]]:
    """``{episode: (first request time, last outcome time)}`` from the task log (of ``model``'s
    tasks alone when given)."""
    tasks = {
        r["task_id"]: r["episode"]
        for r in records
        if r["kind"] == "task" and (model is None or r["model"] == model)
    }
    spans: dict[int, list[float]] = {}
    for r in records:
        episode = tasks.get(r.get("task_id"))
        if episode is None or r["kind"] not in ("message", "outcome"):
            continue
        span = spans.setdefault(episode, [r["t"], r["t"]])
        span[0], span[1] = min(span[0], r["t"]), max(span[1], r["t"])
    return {e: (a, b) for e, (a, b) in spans.items()}


def path_lengths(truth: list[dict[str, Any]], span: tuple[float, float]) -> np.ndarray:
    """``[2]`` each robot's travelled length (px) over the arena's ground truth within ``span``."""
    pos = np.array([r["pos"] for r in truth if span[0] <= r["t"] <= span[1]], np.float64)  # [T, 2, 2]
    if len(pos) < 2:
        return np.zeros(2)
    return np.linalg.norm(np.diff(pos, axis=0), axis=-1).sum(0)


def summarise(folder: Path, fleet: fleet_file.Fleet, episodes: int) -> dict[str, Any]:
    """The demo's figures from its logs (see the module docstring)."""
    records = tasklog.read_records(folder / "tasks.jsonl") if (folder / "tasks.jsonl").exists() else []
    states = tasklog.states(records)
    arena_log = json_lines(folder / "arena.jsonl")
    truth = [r for r in arena_log if r.get("event") == "truth"]
    collisions = [r for r in arena_log if r.get("event") == "collision"]
    spans = episode_spans(records)
    straight = 2 * np.linalg.norm(
        np.asarray(fleet_targets(fleet, "outbound")) - np.asarray(fleet_targets(fleet, "return")), axis=-1
    )  # [2] base -> landmark -> base
    successes, ratios = 0, []
    for episode in range(episodes):
        own = [s for s in states.values() if s.episode == episode]
        span = spans.get(episode)
        hit = span is not None and any(span[0] <= c["t"] <= span[1] for c in collisions)
        if len(own) == 2 * len(fleet.robots) and all(s.status == tasklog.DONE for s in own) and not hit:
            successes += 1
            ratios.append((path_lengths(truth, span) / straight).tolist())
    dropped: Counter[str] = Counter()
    decision_ms: list[float] = []
    for robot in fleet.robots:
        for event in json_lines(folder / f"{robot.name}.log"):
            if event.get("event") == "stopped":
                dropped.update(event.get("dropped", {}))
                decision_ms += event.get("decision_ms", [])
    stop = [r for r in arena_log if r.get("event") == "stop"]
    if stop:
        dropped.update(stop[-1].get("dropped", {}))
    refused = Counter(r["reason"].split(":")[0] for r in records if r["kind"] == "refused")
    return {
        "episodes": episodes,
        "successes": successes,
        "collisions": len(collisions),
        "tasks_logged": len(states),
        "tasks_done": sum(s.status == tasklog.DONE for s in states.values()),
        "tasks_failed": sum(s.status == tasklog.FAILED for s in states.values()),
        "tasks_unresolved": sum(s.status == tasklog.OPEN for s in states.values())
        + max(0, 2 * len(fleet.robots) * episodes - len(states)),
        "dropped_messages": dict(sorted(dropped.items())),
        "refused_messages": dict(sorted(refused.items())),
        "frames_lost": stop[-1].get("frames_lost") if stop else None,
        "path_over_straight_mean": round(float(np.mean(ratios)), 3) if ratios else None,
        "decisions": len(decision_ms),
        "decision_ms_median": round(float(np.median(decision_ms)), 3) if decision_ms else None,
        "decision_ms_p99": round(float(np.percentile(decision_ms, 99)), 3) if decision_ms else None,
    }


def fleet_targets(fleet: fleet_file.Fleet, model: str) -> np.ndarray:
    """``[2, 2]`` robot ``i``'s target under ``model`` (from the export's world options)."""
    from marlax.deploy import runtime

    return runtime.load(fleet.model(model), backend="numpy").targets


def simulated(export: Path, start: np.ndarray, max_steps: int = 200) -> np.ndarray:
    """``[T, 2, 2]`` the exported policy's greedy trajectory in the noiseless simulated world."""
    import jax

    import marlax
    from marlax.deploy import runtime

    policy = runtime.load(export, backend="numpy")
    world = policy.description["world"]
    options = {**world["options"], "start_noise": 0.0, "move_noise": 0.0}
    env = marlax.make(world["id"], **options)
    _, state = env.reset(jax.random.PRNGKey(0))
    state = state.replace(pos=jax.numpy.asarray(start, jax.numpy.float32))
    path = [np.asarray(state.pos)]
    for _ in range(max_steps):
        actions = policy.act(policy.observe(np.asarray(state.pos)))
        _, state, _, terminated, truncated, _ = env.step(jax.random.PRNGKey(1), state, actions)
        path.append(np.asarray(state.pos))
        if bool(terminated) or bool(truncated):
            break
    return np.stack(path)


def figure(folder: Path, exports: dict[str, Path], result: dict[str, Any]) -> Path | None:
    """``trajectories.png``: the emulated ground truth of every episode beside the simulated greedy
    paths of both models (outbound from the bases, return from the landmarks)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from marlax.deploy import runtime

    truth = [r for r in json_lines(folder / "arena.jsonl") if r.get("event") == "truth"]
    log = folder / "tasks.jsonl"
    records = tasklog.read_records(log) if log.exists() else []
    if not truth:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(10, 5), constrained_layout=True)
    for ax, model in zip(axes, ("outbound", "return"), strict=True):
        policy = runtime.load(exports[model], backend="numpy")
        other = runtime.load(exports["return" if model == "outbound" else "outbound"], backend="numpy")
        sim = simulated(exports[model], other.targets)
        for n, span in enumerate(episode_spans(records, model).values()):
            pos = np.array([r["pos"] for r in truth if span[0] <= r["t"] <= span[1]])  # [T, 2, 2]
            for i in range(2 if len(pos) else 0):
                label = f"robot{i} emulated" if n == 0 else None
                ax.plot(pos[:, i, 0], pos[:, i, 1], color=f"C{i}", lw=0.6, alpha=0.35, label=label)
        for i in range(2):
            ax.plot(sim[:, i, 0], sim[:, i, 1], color=f"C{i}", lw=2, ls="--", label=f"robot{i} simulated")
            ax.plot(*policy.targets[i], marker="*", color="goldenrod", ms=14, ls="none")
            ax.plot(*other.targets[i], marker="s", color="0.4", ms=9, ls="none")
        ax.set_xlim(0, 400)
        ax.set_ylim(0, 400)
        ax.set_aspect("equal")
        ax.set_title(f"{model}: simulated (dashed) and emulated ground truth")
        ax.legend(loc="upper left", fontsize=7)
    fig.suptitle(
        f"{result['successes']}/{result['episodes']} episodes, {result['collisions']} collisions, "
        f"loss {result['loss']:g}, latency {result['latency_ms']:g} ms",
        wrap=True,
    )
    path = folder / "trajectories.png"
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path
