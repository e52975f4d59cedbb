"""Study specifications: bundled studies, grids, budgets, validation."""

import pytest
import yaml

from marlax.errors import MarlaxError
from marlax.experiment.studydir import StudyDir
from marlax.studies import estimate, grid, plan, spec


def test_bundled_studies_parse_and_plan_under_both_budgets():
    names = spec.available()
    assert "baselines" in names and all(names.values())
    for name in names:
        study = spec.load(name)
        for budget in study.budgets or [name]:
            planned = plan.plan(study, budget)
            assert planned and all(p.error is None for p in planned), [p.error for p in planned]


def test_baselines_study():
    study = spec.load("baselines")
    assert [r.label for r in study.runs] == [
        "spread-ippo-nops",
        "spread-ippo-fups",
        "spread-mappo-nops",
        "spread-mappo-fups",
        "lbf-ippo-nops",
        "lbf-ippo-fups",
        "lbf-mappo-nops",
        "lbf-mappo-fups",
    ]
    assert study.methods() == ["IPPO NoPS", "IPPO FuPS", "MAPPO NoPS", "MAPPO FuPS"]
    quick = {p.job.label: p.config for p in plan.plan(study, "quick")}
    assert all(c.train.seeds == 3 and c.train.eval_greedy for c in quick.values())
    assert quick["lbf-mappo-fups"].algo.critic == "centralised"
    assert (
        quick["lbf-ippo-nops"].sharing.scheme == "none"
        and quick["spread-mappo-fups"].sharing.scheme == "full"
    )
    assert len(study.report.tables) == 1
    changes = plan.budget_changes(study)
    assert "train.seeds: 10 -> 3" in changes
    assert "train.total_steps: 20,000,000 -> 500,000 (lbf)" in changes


def test_quick_budgets_fit_their_stated_time(tmp_path):
    for name in spec.available():
        study = spec.load(name)
        if not study.budgets:
            continue
        planned = plan.plan(study, "quick")
        seconds, _ = estimate.study_seconds(StudyDir(tmp_path / name), planned, study.reference, planned)
        assert seconds is not None and seconds < study.quick_minutes * 60, (name, seconds)


def test_grid_entries_expand_to_labelled_runs():
    study = spec.from_dict(
        {
            "tasks": {"t": {}},
            "runs": [
                {
                    "task": "t",
                    "method": "IPPO",
                    "preset": "ippo_spread",
                    "grid": {"sharing.scheme": ["none", "full+id"], "algo.lr": [1e-3, 3e-4]},
                    "names": {"sharing.scheme": {"none": "NoPS"}},
                }
            ],
        },
        "g",
    )
    assert [r.method for r in study.runs] == [
        "IPPO NoPS algo.lr=0.001",
        "IPPO NoPS algo.lr=0.0003",
        "IPPO sharing.scheme=full+id algo.lr=0.001",
        "IPPO sharing.scheme=full+id algo.lr=0.0003",
    ]
    assert study.runs[2].label == "t-ippo-sharing.scheme-fullplusid-algo.lr-0.001"
    assert study.runs[3].overrides == ("sharing.scheme=full+id", "algo.lr=0.0003")


def test_shared_settings_are_anchors_in_x_keys_and_nested_overrides_flatten():
    text = """
x-settings:
  - &fast [algo.lr=1e-3, algo.num_envs=4]
tasks: {t: {}}
runs:
  - {task: t, method: A, preset: ippo_spread, overrides: [*fast, sharing.scheme=none]}
"""
    study = spec.from_dict(yaml.safe_load(text), "x")
    assert study.runs[0].overrides == ("algo.lr=1e-3", "algo.num_envs=4", "sharing.scheme=none")
    with pytest.raises(MarlaxError, match=r"runs\[0\].overrides: 3 is not a KEY=VALUE override"):
        spec.from_dict({"tasks": {"t": {}}, "runs": [{"task": "t", "preset": "p", "overrides": [[3]]}]}, "y")


def test_grid_options_of_the_command_line():
    assert grid.parse_option("sharing.scheme=none,full,[0,0,1]") == (
        "sharing.scheme",
        ["none", "full", "[0,0,1]"],
    )
    assert grid.value_text([0, 0, 1]) == "[0,0,1]" and grid.value_text(True) == "true"
    for bad in ("sharing.scheme", "=a,b", "a.b=x,,y"):
        with pytest.raises(MarlaxError):
            grid.parse_option(bad)


@pytest.mark.parametrize(
    "data, message",
    [
        (
            {"tasks": {"t": {}}, "runs": [{"task": "t", "preset": "p"}], "seed": 3},
            "unknown key 'seed'.*seeds",
        ),
        ({"tasks": {"t": {}}, "runs": [{"task": "u", "preset": "p"}]}, "runs\\[0\\].task 'u'"),
        ({"tasks": {"t": {}}, "runs": [{"task": "t"}]}, "needs a preset"),
        ({"tasks": {"t": {}}, "runs": [{"task": "t", "preset": "p"}] * 2}, "the label 't-p'"),
        ({"tasks": {"t": {}}, "runs": []}, "non-empty list of runs"),
        (
            {
                "tasks": {"t": {}},
                "runs": [{"task": "t", "preset": "p"}],
                "report": {"tables": [{"metrics": ["x"]}]},
            },
            "unknown report metric 'x'",
        ),
        (
            {"tasks": {"t": {}}, "runs": [{"task": "t", "preset": "p"}], "budgets": {"quick": {}}},
            "quick and a full",
        ),
        (
            {"tasks": {"t": {}}, "runs": [{"task": "t", "preset": "p", "grid": {"a.b": []}}]},
            "non-empty list of values",
        ),
    ],
)
def test_bad_specifications_are_one_line_errors(data, message):
    with pytest.raises(MarlaxError, match=message) as err:
        spec.from_dict(data, "bad")
    assert "\n" not in str(err.value)


def test_bad_run_configurations_are_planned_as_errors():
    study = spec.from_dict(
        {"tasks": {"t": {}}, "runs": [{"task": "t", "preset": "ippo_spread", "overrides": ["algo.lr=-1"]}]},
        "x",
    )
    (planned,) = plan.plan(study, "x")
    assert planned.config is None and "algo.lr must be > 0" in planned.error


def test_unknown_studies_suggest_names(tmp_path):
    with pytest.raises(MarlaxError, match="did you mean: baselines"):
        spec.load("baseline")
    with pytest.raises(MarlaxError, match="does not exist"):
        spec.load(str(tmp_path / "none.yaml"))
    path = tmp_path / "mine.yaml"
    path.write_text("# my study\ntasks: {t: {}}\nruns: [{task: t, preset: ippo_spread}]\n")
    study = spec.load(str(path))
    assert study.name == "mine" and study.description == "my study"
