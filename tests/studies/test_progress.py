"""The study's progress bar and its time estimates."""

from marlax.experiment.studydir import StudyDir
from marlax.studies import estimate, plan, spec
from marlax.studies.progress import StudyProgress, duration


def test_durations_read_in_seconds_minutes_and_hours():
    assert [duration(x) for x in (45, 720, 3 * 3600 + 300, float("nan"))] == [
        "45 s",
        "12 min",
        "3 h 05 min",
        "unknown",
    ]


def test_progress_counts_runs_and_steps(monkeypatch):
    now = [0.0]
    monkeypatch.setattr("marlax.studies.progress.time.perf_counter", lambda: now[0])
    bar = StudyProgress(
        False, "s", runs=3, runs_done=1, total_steps=3000, steps_done=1000, estimate_seconds=600
    )
    assert bar._fields() == {"runs": "1/3", "speed": "waiting", "left": "10 min"}
    bar.start_run("a", steps_before=0)
    now[0] = 20.0
    bar.chunk({"env_steps": 250, "steps_per_second": 123.0}, seeds=2)  # 500 steps in 20 s
    assert bar.done == 1500 and bar.speed == "a: 123 steps/s"
    assert bar._fields()["left"] == "60 s"  # 1500 steps left at 25 steps/s
    bar.end_run(1000)
    assert bar.runs_done == 2 and bar.done == 2000
    bar.end_run(1000, trained=False)  # a failed run counts as done, not towards the rate
    assert bar.runs_done == 3 and bar.done == 3000 and bar.session_steps == 1000
    lines = []
    StudyProgress(False, "s", 1, 0, 1, 0, log=lines.append).log("hello")
    assert lines == ["hello"]


def test_estimates_scale_to_this_machine_from_finished_runs(tmp_path):
    study = spec.from_dict(
        {
            "tasks": {"t": {}},
            "runs": [
                {"task": "t", "preset": "ippo_spread", "grid": {"train.seed": [0, 1]}},
            ],
            "reference": {"compile_seconds": 10, "steps_per_second": {"t-train.seed-0": 1000}},
        },
        "e",
    )
    planned = plan.plan(study, "e", seeds=1)
    steps = planned[0].env_steps
    directory = StudyDir(tmp_path)
    seconds, basis = estimate.study_seconds(directory, planned, study.reference, planned)
    assert seconds == 2 * (10 + steps / 1000)  # the run without a rate takes its task's mean rate
    assert "measured" in basis
    directory.record("t-train.seed-0", "finished", seconds=2 * (10 + steps / 1000), steps=steps)
    seconds, basis = estimate.study_seconds(directory, planned[1:], study.reference, planned)
    assert seconds == 2 * (10 + steps / 1000) and "2.00x" in basis
