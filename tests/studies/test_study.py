"""Running studies: the local executor, resuming after a kill, failures, the Ray executor."""

import dataclasses
import json
import os
import pathlib
import shutil
import subprocess
import sys

import jax
import pytest

from marlax.analysis.report import WALL_TIME
from marlax.experiment import runner
from marlax.experiment.studydir import StudyDir
from marlax.studies import spec
from marlax.studies import study as studies
from marlax.studies.execute import FAILED, FINISHED
from marlax.studies.local import LocalExecutor
from marlax.studies.ray_executor import worker_flags
from tests.analysis.fake_runs import fake_run
from tests.reference_packages import require
from tests.session_dir import session_dir
from tests.studies.tiny_study import LABELS, tiny_study

ROOT = pathlib.Path(__file__).resolve().parents[2]
QUIET = {"progress": False, "log": lambda _: None}


def run_tiny(path: pathlib.Path, executor=None) -> studies.Result:
    opened = studies.open_study(tiny_study(), str(path), "tiny")
    return studies.run(opened, executor or LocalExecutor(), **QUIET)


@pytest.fixture(scope="session")
def local_study(tmp_path_factory, request):
    """The tiny study trained by the local executor, once per test session (pytest-xdist workers
    share it through a lock, so it is trained once however the tests are distributed)."""
    with session_dir(tmp_path_factory, request, "tiny-local-study") as path:
        if not (path / "report.md").is_file():
            result = run_tiny(path)
            assert result.finished == LABELS, result.failed
    return path


def results_part(path: pathlib.Path) -> str:
    """The report up to its wall-time section (timings differ between any two runs)."""
    return (path / "report.md").read_text().split(WALL_TIME)[0]


def test_local_study_trains_every_run_and_writes_the_report(local_study):
    path = local_study
    directory = StudyDir(path)
    assert {label: entry["state"] for label, entry in directory.status().items()} == dict.fromkeys(
        LABELS, FINISHED
    )
    record = directory.study()
    assert [job["label"] for job in record["jobs"]] == LABELS
    for label in LABELS:
        run = directory.run(label)
        assert run.read_json("summary.json")["finished"]
        phases = {row["phase"] for row in run.read_rows("eval.csv")}
        assert phases == {"train", "final"}  # periodic evaluations during training
    text = (path / "report.md").read_text()
    assert "| simple_spread (tiny) | seed 0 steps 256 | 2 |" in text
    assert (path / "figures" / "curves-spread.png").is_file()


def test_a_second_call_skips_finished_runs(local_study, monkeypatch):
    path = local_study
    before = results_part(path)

    def refuse(*args, **kwargs):
        raise AssertionError("a finished run was trained again")

    monkeypatch.setattr(runner, "train", refuse)
    result = run_tiny(path)
    assert result.finished == LABELS and results_part(path) == before


KILLED = """
import os, signal, sys
import jax
jax.config.update("jax_compilation_cache_dir", sys.argv[2])
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
from marlax.experiment.checkpoint import Checkpoints
from marlax.studies import study as studies
from marlax.studies.local import LocalExecutor
from tests.studies.tiny_study import tiny_study

save, saved = Checkpoints.save, []

def save_then_die(self, *args, **kwargs):
    save(self, *args, **kwargs)
    saved.append(1)
    if len(saved) == 3:  # the first run has 2 chunks: die after the second run's first checkpoint
        os.kill(os.getpid(), signal.SIGKILL)

Checkpoints.save = save_then_die
opened = studies.open_study(tiny_study(), sys.argv[1], "tiny")
studies.run(opened, LocalExecutor(), progress=False, log=lambda _: None)
"""


def test_a_killed_study_restarted_gives_the_same_report(local_study, tmp_path):
    reference = local_study
    path = tmp_path / "killed"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "XLA_FLAGS": worker_flags(len(jax.devices()))}
    cache = jax.config.jax_compilation_cache_dir
    done = subprocess.run([sys.executable, "-c", KILLED, str(path), cache], env=env, cwd=ROOT, timeout=300)
    assert done.returncode == -9
    directory = StudyDir(path)
    assert directory.finished(LABELS[0]) and not directory.finished(LABELS[1])
    assert directory.run(LABELS[1]).read_rows("metrics.csv")  # killed halfway through the second run
    result = run_tiny(path)
    assert result.finished == LABELS
    assert results_part(path) == results_part(reference)
    for label in LABELS:
        for name in ("metrics.csv", "eval.csv"):
            assert (path / "runs" / label / name).read_text() == (
                reference / "runs" / label / name
            ).read_text()
    assert (path / "figures" / "curves-spread.png").read_bytes() == (
        reference / "figures" / "curves-spread.png"
    ).read_bytes()


def test_failed_runs_are_recorded_and_the_study_goes_on(tmp_path, monkeypatch):
    def fake_train(config, run, preset, **kwargs):
        if config.train.seed == 3 and config.train.total_steps == 256:
            raise runner.TrainingDiverged("policy_loss became non-finite at update 3 (seed index 1); stopped")
        fake_run(run.path, final=[1.0, 2.0], curve={64: [0.0, 0.5]})
        return run.read_json("summary.json")

    monkeypatch.setattr(runner, "train", fake_train)
    runs = [
        {
            "task": "spread",
            "preset": "ippo_spread",
            "grid": {"train.seed": [0, 3], "train.total_steps": [256, 384]},
        },
        {"task": "spread", "method": "bad", "preset": "ippo_spread", "overrides": ["algo.lr=-1"]},
    ]
    opened = studies.open_study(tiny_study(runs), str(tmp_path / "s"), "tiny")
    result = studies.run(opened, LocalExecutor(), **QUIET)
    bad = "spread-train.seed-3-train.total-steps-256"
    assert set(result.failed) == {bad, "spread-bad"} and len(result.finished) == 3
    status = StudyDir(tmp_path / "s").status()
    assert status[bad] == {
        "state": FAILED,
        "reason": status[bad]["reason"],
        "seconds": status[bad]["seconds"],
    }
    assert status[bad]["reason"].startswith("policy_loss became non-finite at update 3")
    assert "algo.lr must be > 0" in status["spread-bad"]["reason"]
    text = result.report.read_text()
    assert f"- {bad}: policy_loss became non-finite at update 3" in text
    assert "- spread-bad: algo.lr must be > 0" in text


def test_a_directory_holding_another_study_is_refused(local_study, tmp_path):
    path = local_study
    other = tiny_study([{"task": "spread", "preset": "ippo_spread", "overrides": ["train.total_steps=128"]}])
    with pytest.raises(Exception, match="holds another study"):
        studies.open_study(other, str(path), "tiny")
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "file").write_text("")
    with pytest.raises(Exception, match="not a study directory"):
        studies.open_study(other, str(tmp_path / "x"), "tiny")


def test_reopening_with_other_report_options_keeps_the_runs_and_takes_the_new_options(local_study, tmp_path):
    path = tmp_path / "copy"
    shutil.copytree(local_study, path)
    before = json.loads((path / "study.json").read_text())
    tables = (spec.Table("Final only", ("final_return",)),)
    edited = dataclasses.replace(tiny_study(), report=spec.Report(tables=tables))
    opened = studies.open_study(edited, str(path), "tiny")
    assert opened.todo() == []  # nothing to train again
    after = json.loads((path / "study.json").read_text())
    assert after["report"]["tables"] == [{"title": "Final only", "metrics": ["final_return"], "tasks": []}]
    del after["report"], before["report"]
    assert after == before
    text = studies.run(opened, LocalExecutor(), **QUIET).report.read_text()
    assert "### Final only" in text and "### Evaluation return" not in text


@pytest.mark.filterwarnings("ignore:os.fork:RuntimeWarning")  # Ray starts its processes from this one
def test_ray_executor_matches_the_local_executor(local_study, tmp_path):
    """Two of the tiny study's runs (a budget that trains only those), one per Ray worker, give the
    local executor's files for them."""
    ray = require("ray")  # the test extra installs ray
    from marlax.studies.ray_executor import RayExecutor

    reference = local_study
    pair = [LABELS[0], LABELS[3]]
    study = tiny_study(budgets={"quick": {"only": pair}, "full": {}})
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        executor = RayExecutor(cpus_per_run=1, devices_per_run=len(jax.devices()))
        opened = studies.open_study(study, str(tmp_path / "ray"), "quick")
        result = studies.run(opened, executor, **QUIET)
    finally:
        ray.shutdown()
    assert result.finished == pair, result.failed
    for label in pair:
        for name in ("metrics.csv", "eval.csv"):
            ours = (tmp_path / "ray" / "runs" / label / name).read_text()
            assert ours == (reference / "runs" / label / name).read_text(), (label, name)
    jobs = json.loads((reference / "study.json").read_text())["jobs"]
    assert json.loads((tmp_path / "ray" / "study.json").read_text())["jobs"] == [
        job for job in jobs if job["label"] in pair
    ]
