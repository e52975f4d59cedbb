"""The whole deployed system as separate processes on loopback: ``marlax deploy demo`` end to end, and
a robot agent killed mid-episode.

The policies are linear actors with hand-set weights (each robot steps along the axis of its larger
distance to its own target), exported as a trained run would be, so the system is tested without
minutes of training; ``benchmarks/deploy_demo.py`` runs the demo with the trained presets.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import jax
import numpy as np
import pytest

import marlax.policy
from marlax.deploy import demo, export, policies, tasklog
from marlax.experiment import config as cfg

ROOT = Path(__file__).resolve().parents[2]
UP, DOWN, LEFT, RIGHT = 0, 1, 2, 3


def steering_export(task: str, folder: Path) -> Path:
    """A linear MAAC actor per robot on Table 1's features: robot ``i`` scores up, down, left, right
    by ``+dy, -dy, -dx, +dx`` of (its own target ``i`` minus itself), so its greedy move is along the
    larger of the two."""
    data: dict = {}
    for text in (
        "env.id=base_goal_continuous-v0",
        f"env.options.task={task}",
        "algo.name=maac",
        "network.kind=linear",
        "sharing.scheme=none",
        "train.seeds=1",
    ):
        data = cfg.merge(data, cfg.parse_override(text))
    config = cfg.from_dict(data)
    policy, env = marlax.policy.from_config(config)
    w = np.zeros((2, 4, env.spec.obs_dim), np.float32)  # [K, A, D]; features 2i, 2i+1: target i - self
    for i in range(2):
        dx, dy = 2 * i, 2 * i + 1
        w[i, UP, dy], w[i, DOWN, dy], w[i, LEFT, dx], w[i, RIGHT, dx] = 1.0, -1.0, -1.0, 1.0
    params = jax.tree_util.tree_map(lambda x: x[None], policy.init(jax.random.PRNGKey(0)))
    params["actor"]["w"] = w[None]
    loaded = marlax.policy.Loaded(policy, params, env, config, "", 1)
    return export.export_loaded(loaded, folder, seed=0)


@pytest.fixture(scope="module")
def exports(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("steering")
    return {model: steering_export(model, root / model) for model in policies.MODELS}


def test_demo_command_runs_the_episodes_and_prints_its_result(prosody_installed, exports, tmp_path):
    """``marlax deploy demo`` with a lossy, late camera, on exports found in its cache."""
    cache = tmp_path / "cache"
    for model, preset in policies.presets_of("maac").items():
        target = cache / f"{preset}-{policies.config_key(preset)}" / "export"
        target.parent.mkdir(parents=True)
        os.symlink(exports[model], target)
    out = tmp_path / "demo"
    args = ["--episodes", "2", "--loss", "0.2", "--latency-ms", "50", "--out", str(out)]
    done = subprocess.run(
        [sys.executable, "-m", "marlax.cli", "deploy", "demo", *args],
        capture_output=True,
        text=True,
        timeout=240,
        cwd=tmp_path,
        env={**os.environ, "MARLAX_DEPLOY_CACHE": str(cache), "PYTHONPATH": str(ROOT)},
    )
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result == json.loads((out / "result.json").read_text())
    assert (result["episodes"], result["successes"], result["collisions"]) == (2, 2, 0), result
    assert (result["tasks_logged"], result["tasks_unresolved"]) == (8, 0), result
    assert set(result["dropped_messages"]) >= {"unauthenticated", "malformed", "truncated", "replayed"}
    assert result["frames_lost"] > 0  # 20% of the camera frames never reached the tracker
    assert result["decisions"] > 20 and result["decision_ms_median"] > 0
    assert (out / "trajectories.png").stat().st_size > 10_000
    states = tasklog.states(tasklog.read_records(out / "tasks.jsonl"))
    assert sorted(s.status for s in states.values()) == ["done"] * 8


def test_a_robot_agent_killed_mid_episode_fails_its_tasks_and_the_other_robot_finishes(
    prosody_installed, exports, tmp_path
):
    path = demo.demo_fleet(
        tmp_path / "fleet", exports, broker={"reply_by_s": 2.0, "task_timeout_s": 6.0, "retries": 1}
    )
    with demo.system(path, log=lambda _: None) as (procs, fleet):
        broker = procs.start_broker("--episodes", "2")
        log = tmp_path / "fleet" / "robot1.log"
        deadline = time.monotonic() + 60
        while '"event": "agree"' not in (log.read_text() if log.exists() else ""):
            assert time.monotonic() < deadline, "robot1 never agreed to a task"
            time.sleep(0.05)
        time.sleep(0.5)  # mid-task: robot1 is driving
        procs.children["robot1"].send_signal(signal.SIGKILL)
        assert broker.wait(120) == 0
    records = tasklog.read_records(tmp_path / "fleet" / "tasks.jsonl")
    states = tasklog.states(records)
    assert len(states) == 8
    outcomes = [r for r in records if r["kind"] == "outcome"]
    assert sorted(r["task_id"] for r in outcomes) == sorted(states)  # each task ended exactly once
    killed = states["e0000-outbound-robot1"]
    assert killed.agreed and killed.status == "failed"
    assert "no inform or failure" in killed.outcome["reason"], killed.outcome
    assert all(s.status == "failed" for s in states.values() if s.robot == "robot1")
    assert states["e0000-outbound-robot0"].status == "done"  # the other robot finished its task
    arena = demo.json_lines(tmp_path / "fleet" / "arena.jsonl")
    assert not [r for r in arena if r.get("event") == "collision"]
    truth = [np.array(r["pos"]) for r in arena if r.get("event") == "truth"]
    np.testing.assert_allclose(truth[-1], truth[-10])  # both robots stopped before the system ended
