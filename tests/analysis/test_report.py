"""Reports are recomputed from run directories with known metrics."""

import json
import math

import numpy as np
import pytest

from marlax.analysis import metrics, report, stats
from marlax.analysis.figures import steps_label
from marlax.errors import MarlaxError
from tests.analysis.fake_runs import fake_run, fake_study

CURVE = {100: [0.0, 0.0, 0.0], 200: [1.0, 1.0, 1.0]}


@pytest.fixture
def study(tmp_path):
    return fake_study(
        tmp_path / "study",
        {
            ("a", "M1"): {"final": [1.0, 2.0, 3.0], "curve": CURVE},
            ("a", "M2"): {"final": [1.2, 1.8, 2.4], "curve": CURVE},
            ("b", "M1"): {"final": [10.0, 10.0, 10.0], "curve": CURVE},
        },
        {"a": "Task A", "b": "Task B"},
        failed={("b", "M2"): "policy_loss became non-finite at update 3 (seed index 0); stopped"},
    )


def row(text, task, method):
    return next(line for line in text.splitlines() if line.startswith(f"| {task} | {method} |"))


def test_table_is_recomputed_from_the_runs_csv_files(study):
    path = report.write(study)
    text = path.read_text()
    # M1 on task A: final returns 1, 2, 3 (mean 2, population std 0.816); best of the task: bold.
    m1 = row(text, "Task A", "M1").split(" | ")
    assert m1[2:4] == ["3", "**2.000 ± 0.816**"]
    low, high = (float(x) for x in m1[4].split("[")[1].rstrip("]").split(", "))
    assert m1[4].startswith("2.000 [") and 1.0 <= low < 2.0 < high <= 3.0
    # Best return during training: max over periodic and final evaluations per seed = 1, 2, 3.
    assert m1[5] == "**2.000 ± 0.816**"
    # AUC: trapezoid over steps 100, 200, 400 (the final evaluation) / 300, per seed.
    per_seed = [(50 + (1 + f) / 2 * 200) / 300 for f in (1.0, 2.0, 3.0)]
    assert m1[7] == f"**{np.mean(per_seed):.3f} ± {np.std(per_seed):.3f}**"
    # M2: mean 1.8 + std 0.490 reaches the best mean 2.0, so it is marked within one std.
    assert row(text, "Task A", "M2").split(" | ")[3] == "1.800 ± 0.490 †"
    assert "**10.00 ± 0.000**" in row(text, "Task B", "M1")
    # The failed run is listed with its reason, and it is not in the tables.
    assert not any(line.startswith("| Task B | M2 |") for line in text.splitlines())
    assert "failed: policy_loss became non-finite at update 3" in text
    # Aggregate over tasks: only methods with results in every task.
    assert "| all tasks (normalised) | M1 |" in text and "| all tasks (normalised) | M2 |" not in text
    assert "Budget: **quick**" in text and "train.total_steps: 1,000 -> 400" in text
    assert "commit: abc123" in text and "Test CPU" in text
    assert "[runs/a-m1](runs/a-m1/)" in text
    for task in ("a", "b"):
        assert (study / "figures" / f"curves-{task}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"](figures/curves-{task}.png)" in text


def test_eval_curves_draw_world_metrics_of_the_evaluations_over_training(tmp_path):
    world = {"coverage": [0.5, 0.7, 0.9]}
    path = fake_study(
        tmp_path / "study",
        {("a", "M1"): {"final": [1.0, 2.0, 3.0], "curve": CURVE, "world": world}},
        {"a": "Task A"},
    )
    record = json.loads((path / "study.json").read_text())
    record["report"]["eval_curves"] = ["world:coverage", "world:absent"]
    (path / "study.json").write_text(json.dumps(record))
    text = report.write(path).read_text()
    figure = path / "figures" / "curves-a-coverage.png"
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and "](figures/curves-a-coverage.png)" in text
    assert "Evaluation coverage (" in text
    assert not (path / "figures" / "curves-a-absent.png").exists()  # no run reports it: no figure
    run = metrics.load(path / "runs" / "a-m1")
    steps, values = metrics.eval_curve(run, "coverage")
    np.testing.assert_allclose(steps, [100, 200, 400])
    np.testing.assert_allclose(values[:, -1], world["coverage"])  # the final evaluation's values


def test_report_changes_when_the_csv_files_change(study):
    first = report.write(study).read_text()
    rows = (study / "runs" / "a-m1" / "eval.csv").read_text().replace(",3.0,1.0", ",30.0,1.0")
    (study / "runs" / "a-m1" / "eval.csv").write_text(rows)
    second = report.write(study).read_text()
    assert first != second and "**11.00 ± 13.44**" in row(second, "Task A", "M1")


def test_report_is_deterministic(study):
    assert report.write(study).read_text() == report.write(study).read_text()


def test_runs_without_periodic_evaluation_columns_are_final(tmp_path):
    run = fake_run(tmp_path / "old", final=[1.0, 3.0], phases=False)
    data = metrics.load(run.path)
    assert {r.phase for r in data.evals} == {"final"}
    assert metrics.per_seed(data, "final_return") == {0: 1.0, 1: 3.0}
    assert metrics.per_seed(data, "max_return") == {0: 1.0, 1: 3.0}
    assert metrics.per_seed(data, "auc") == {}
    assert metrics.random_value(data, "final_return") == -10.0


def test_world_metrics_become_columns_and_are_not_ranked(tmp_path):
    study = fake_study(
        tmp_path / "w",
        {
            ("a", "M1"): {"final": [1.0, 2.0, 3.0], "world": {"coverage": [0.5, 0.6, 0.7]}},
            ("a", "M2"): {"final": [0.0, 0.0, 0.0], "world": {"coverage": [0.9, 0.9, 0.9]}},
        },
        {"a": "Task A"},
        metrics=("final_return", "auc", "world"),
    )
    text = report.write(study).read_text()
    assert "final coverage (per-step mean): mean ± std" in text  # not a metric the world declares
    assert row(text, "Task A", "M1").split(" | ")[5] == "0.600 ± 0.082"
    assert row(text, "Task A", "M2").split(" | ")[5] == "0.900 ± 0.000"  # best coverage, not bold
    assert "area under the curve / step range: no periodic evaluations in these runs" in text
    assert "(These runs have no periodic evaluations, so the training return is shown.)" in text


def test_world_metric_columns_say_their_kind_and_the_random_baseline_is_not_ranked(tmp_path):
    study = fake_study(
        tmp_path / "k",
        {
            ("a", "M1"): {"final": [1.0, 2.0], "random": -5.0, "world": {"collisions": [3.0, 5.0]}},
            ("a", "M2"): {"final": [0.0, 0.0], "random": -3.0, "world": {"collisions": [1.0, 1.0]}},
        },
        {"a": "Task A"},
        metrics=("final_return", "random_return", "world"),
    )
    text = report.write(study).read_text()
    # simple_spread-v3 (the fake runs' world) declares collisions a total per episode.
    assert "final collisions (total per episode): mean ± std" in text
    assert "a rate per episode (the fraction of episodes in which the event happened)" in text
    m1, m2 = row(text, "Task A", "M1").split(" | "), row(text, "Task A", "M2").split(" | ")
    assert m1[3] == "**1.500 ± 0.500**"  # the methods' own return is ranked
    assert m2[5] == "-3.000 ± 0.000" and "**" not in m1[5] + m2[5]  # the baseline's column is not
    assert "The uniform random policy is a baseline, not a method" in text


def test_a_folder_of_plain_runs_is_reported(tmp_path):
    fake_run(tmp_path / "runs" / "one", final=[1.0, 2.0], curve=CURVE, preset="p")
    fake_run(tmp_path / "runs" / "two", final=[3.0, 4.0], curve=CURVE, preset="p")
    text = report.write(tmp_path).read_text()
    assert "| p | two | 2 | **3.500 ± 0.500** |" in text
    (tmp_path / "empty").mkdir()
    with pytest.raises(MarlaxError, match="no run directories"):
        report.write(tmp_path / "empty")


def test_interquartile_mean_and_stratified_bootstrap():
    summary = stats.summarise([list(range(1, 9))])
    assert summary.iqm == pytest.approx(4.5) and summary.mean == pytest.approx(4.5)
    assert summary.low < 4.5 < summary.high
    assert stats.summarise([list(range(1, 9))]) == summary  # seeded
    # Strata are resampled separately: a stratum of one value always contributes that value.
    low, high = stats.stratified_bootstrap([[5.0], [5.0, 5.0]])
    assert low == high == 5.0
    assert math.isnan(stats.summarise([[]]).mean)


def test_step_ticks_read_in_thousands_and_millions():
    assert [steps_label(x) for x in (0, 500, 100_000, 1_000_000, 2_500_000)] == [
        "0",
        "500",
        "100k",
        "1M",
        "2.5M",
    ]


def test_study_record_is_not_modified_by_the_report(study):
    before = (study / "study.json").read_text()
    report.write(study)
    assert json.loads((study / "study.json").read_text()) == json.loads(before)


def test_a_table_limited_to_some_tasks_shows_only_their_rows_and_no_aggregate(study):
    record = json.loads((study / "study.json").read_text())
    record["report"]["tables"].append({"title": "Task B only", "metrics": ["final_return"], "tasks": ["b"]})
    (study / "study.json").write_text(json.dumps(record))
    text = report.write(study).read_text()
    limited = text.split("### Task B only", 1)[1].split("###", 1)[0]
    assert "| Task B | M1 |" in limited
    assert "| Task A |" not in limited and "all tasks (normalised)" not in limited
    first = text.split("### Returns", 1)[1].split("### Task B only", 1)[0]
    assert "| Task A | M1 |" in first and "| all tasks (normalised) | M1 |" in first


def test_a_table_naming_a_task_the_study_lacks_is_an_error():
    from marlax.studies import spec

    data = {"tasks": {"t": {}}, "runs": [{"task": "t", "preset": "p"}]}
    data["report"] = {"tables": [{"title": "T", "metrics": ["final_return"], "tasks": ["u"]}]}
    with pytest.raises(MarlaxError, match="report table 'T' names task 'u', which is not the study's"):
        spec.from_dict(data, "s", "a study")


def test_figures_an_earlier_report_wrote_under_other_names_are_removed(study):
    stale = study / "figures" / "episode-a-m1-seed0-greedy.gif"
    stale.parent.mkdir(parents=True, exist_ok=True)
    stale.write_bytes(b"GIF89a")
    text = report.write(study).read_text()
    assert not stale.exists()
    assert (study / "figures" / "curves-a.png").is_file() and "](figures/curves-a.png)" in text


def test_a_verdict_states_the_budget_steps_and_seeds_it_rests_on(tmp_path):
    from marlax.analysis import claims

    two = metrics.load(fake_run(tmp_path / "two", [1.0, 2.0], curve={120_000: [0.5, 1.0]}).path)
    three = metrics.load(fake_run(tmp_path / "three", [1.0, 2.0, 3.0], curve={2_000_000: [1.0] * 3}).path)
    assert claims.steps_per_seed(two) == 120_000
    assert claims.basis([two], "quick") == (
        "quick budget, 120k steps per seed, 2 seeds (few: a measurement, not the claim settled)"
    )
    assert claims.basis([three], "cpu") == "cpu budget, 2M steps per seed, 3 seeds"
    assert claims.basis([two, three], None).startswith("120k-2M steps per seed, 2-3 seeds (few")
    assert claims.basis([], "quick") == ""
