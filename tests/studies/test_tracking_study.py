"""The tracking study: its runs under both budgets, what each resolves to (learner, scripted prey,
sharing, shaping, radius), every run's policy built on its world, and a quick estimate that fits."""

import pytest

import marlax.policy
from marlax.algos.teams import TeamPolicy
from marlax.studies import plan, spec
from marlax.studies.estimate import run_seconds

COOP = ["coop-sac-shared", "coop-sac-independent", "coop-ppo-ppo-shared", "coop-ppo-ppo-independent"]
SAC_VARIANTS = [
    "shaping-sac-shared-eq4",
    "shaping-sac-shared-eq4pluseq5",
    "radius-sac-shared-r-0.5",
    "radius-sac-shared-r-0.3",
]
COMP = ["comp-sac-shared", "comp-sac-independent", "comp-ppo-shared", "comp-ppo-independent"]


@pytest.fixture(scope="module")
def study():
    return spec.load("tracking")


@pytest.fixture(scope="module")
def plans(study):
    return {budget: {p.job.label: p for p in plan.plan(study, budget)} for budget in ("quick", "full")}


def test_the_runs_of_both_budgets(plans):
    assert set(plans["full"]) == {*COOP, *SAC_VARIANTS, *COMP}
    assert set(plans["quick"]) == {*COOP, *SAC_VARIANTS, *COMP[:2]}
    for budget, planned in plans.items():
        bad = {label: p.error for label, p in planned.items() if p.config is None}
        assert not bad, (budget, bad)
        assert {p.config.train.seeds for p in planned.values()} == {3 if budget == "quick" else 5}


def test_each_run_is_the_papers_arm(plans):
    full = {label: p.config for label, p in plans["full"].items()}
    for label in [*COOP, *SAC_VARIANTS]:
        options = full[label].env.options
        assert options["scripted"] == [4, 5] and options["script"] == "random", label
        assert full[label].algo.name == ("ppo" if "ppo" in label else "sac")
        assert full[label].sharing.scheme == ("none" if label.endswith("independent") else "full")
    assert full["shaping-sac-shared-eq4"].env.options["shaping"] == ["pursuit"]
    assert full["shaping-sac-shared-eq4pluseq5"].env.options["shaping"] == ["pursuit", "spread"]
    assert full["radius-sac-shared-r-0.3"].env.options["obs_radius"] == 0.3
    for label in COMP:
        config = full[label]
        assert config.algo.name == "teams" and "scripted" not in config.env.options
        assert [s.algo.name for s in config.algo.specs] == ["sac" if "sac" in label else "ppo"] * 2
    for config in full.values():
        assert config.algo.gamma == 0.95 if config.algo.name != "teams" else True
        assert config.network.actor_hidden == (64, 64) and config.env.options["max_cycles"] == 100
        assert config.env.options["force_actions"] and config.env.options["capture_reward"] == "individual"


def test_every_run_builds_its_policy(plans):
    for label, planned in plans["full"].items():
        policy, env = marlax.policy.from_config(planned.config)
        assert env.spec.num_agents == (6 if label.startswith("comp") else 4), label
        assert isinstance(policy, TeamPolicy) == label.startswith("comp")


def test_quick_estimate_fits_its_minutes(study, plans):
    planned = list(plans["quick"].values())
    seconds = sum(run_seconds(p, study.reference, planned) for p in planned)
    assert seconds < 60 * study.quick_minutes


def test_a_check_compares_a_run_with_its_random_policy(tmp_path):
    """``than_metric`` gives the second point a metric of its own: trained against random returns."""
    from marlax.analysis import claims
    from marlax.analysis import metrics as m
    from tests.analysis.fake_runs import fake_run

    run = m.load(fake_run(tmp_path / "run", final=[20.0, 22.0], random=3.0).path)
    assert m.per_seed(run, "random_return") == {0: 3.0, 1: 3.0}
    spec_ = {"kind": "below", "metric": "random_return", "than_metric": "final_return",
             "a": ["coop", "SAC"], "b": ["coop", "SAC"]}  # fmt: skip
    outcome = claims.check(spec_, lambda task, method: run, {"coop": "Cooperative"}, ["SAC"])
    assert outcome.held and "(random_return)" in outcome.text and "(final_return)" in outcome.text
    above = claims.check({**spec_, "metric": "final_return", "than_metric": "random_return"},
                         lambda task, method: run, {}, ["SAC"])  # fmt: skip
    assert above.held is False
