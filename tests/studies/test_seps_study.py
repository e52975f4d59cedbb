"""The SePS study: its runs under both budgets, and the report pieces it declares (metrics against
swept values, wall time per step, encoder means, claims) rendered from runs with known numbers."""

import json

import pytest

from marlax.analysis import claims, panels, report
from marlax.errors import MarlaxError
from marlax.studies import plan, spec
from tests.analysis.fake_runs import fake_study

METHODS = ["NoPS", "FuPS", "FuPS+id", "SePS"]
TABLE2 = ["bps1", "bps2", "bps3", "bps4", "bpsh1", "bpsh2", "bpsh3", "bpsh100", "bpsh200"]
TABLE2 += ["crware4", "crware8", "crware16", "crware9", "lbf"]
COLOURS = [f"bpsh10-{c}col" for c in range(1, 6)]


@pytest.fixture(scope="module")
def study():
    return spec.load("seps")


def test_full_budget_runs_every_method_on_every_task_at_the_papers_length(study):
    pairs = {(r.task, r.method) for r in study.runs}
    assert {(t, m) for t in TABLE2 for m in METHODS} <= pairs
    assert {(t, m) for t in COLOURS for m in METHODS[:3]} <= pairs
    assert {("crware9", f"SePS K={k}") for k in range(1, 6)} <= pairs
    assert len(study.runs) == len(TABLE2) * 4 + len(COLOURS) * 3 + 1 + 5
    assert study.methods()[:4] == METHODS
    full = study.budget("full")
    assert full.seeds == 5 and not full.overrides and not full.tasks and not full.only
    assert all(full.includes(r) for r in study.runs)
    # Overrides of a few runs resolve to the intended configs at the presets' 125,000 updates.
    by_label = {r.label: r for r in study.runs}
    for label, check in {
        "bpsh100-nops": lambda c: c.env.options["groups"] == [25, 25, 25, 25] and c.sharing.scheme == "none",
        "crware9-seps-k-4": lambda c: c.sharing.scheme == "seps" and c.seps.k == 4,
        "bpsh10-3col-seps": lambda c: c.sharing.scheme == "seps" and c.env.options["groups"] == [4, 3, 3],
    }.items():
        run = by_label[label]
        job = plan.Job(run.label, run.task, run.method, run.preset, run.overrides, 5)
        config = plan.resolve(job)
        assert check(config) and config.num_updates == 125_000 and config.train.seeds == 5, label


def test_quick_budget_keeps_the_issues_checks_possible(study):
    planned = {p.job.label: p for p in plan.plan(study, "quick")}
    assert all(p.config is not None for p in planned.values()), [p.error for p in planned.values()]
    assert all(p.config.train.seeds == 3 for p in planned.values())
    for task in ("bps1", "bpsh1", "crware9", "lbf"):
        assert {f"{task}-{s}" for s in ("nops", "fups", "fupsplusid", "seps")} <= set(planned)
    assert {"bpsh200-fups", "bpsh200-seps"} <= set(planned) and "bpsh200-nops" not in planned
    assert {"crware9-seps-k-1", "crware9-seps-k-3", "crware9-seps-k-5"} <= set(planned)
    assert len(planned) == 27
    changes = plan.budget_changes(study)
    assert any(line.startswith("runs: 77 -> 27 (tasks left out: bps2, bps3") for line in changes)
    assert "seps.pretrain_steps: 8000 -> 2000 (bpsh200)" in changes
    updates = {label: p.config.num_updates for label, p in planned.items()}
    assert updates["bps1-seps"] == 3000 and updates["crware9-seps-k-5"] == 3000
    assert updates["bpsh200-seps"] == 100 and updates["bpsh10-3col-nops"] == 2000
    # 10 periodic evaluations of 10 episodes each.
    config = planned["lbf-fupsplusid"].config
    assert config.train.eval_every == 300 and config.train.eval_episodes == 10
    # Its time estimate fits the promised 45 minutes on the reference machine.
    from marlax.studies.estimate import run_seconds

    total = sum(run_seconds(p, study.reference, list(planned.values())) for p in planned.values())
    assert total <= study.quick_minutes * 60


def test_bad_report_options_are_one_line_errors():
    base = {"tasks": {"a": {}}, "runs": [{"task": "a", "preset": "ippo_spread"}]}
    cases = [
        ({"sweeps": [{"metric": "max_return"}]}, "needs exactly one of tasks"),
        ({"sweeps": [{"tasks": {"zz": 1}}]}, "not a task of the study"),
        ({"claims": [{"claim": "x", "checks": [{"below": ["a", "M"]}]}]}, "below needs than"),
        ({"claims": [{"claim": "x", "checks": [{"ratio": ["a", "M"], "to": ["a", "N"]}]}]}, "between"),
        ({"claims": [{"claim": "x", "checks": [{"best": "M", "metric": "nope"}]}]}, "unknown report metric"),
        ({"step_times": {"tasks": ["b"]}}, "not a task of the study"),
    ]
    for body, message in cases:
        with pytest.raises(MarlaxError, match=message):
            spec.from_dict({**base, "report": body}, "bad")
    with pytest.raises(MarlaxError, match="neither a task nor a run label"):
        spec.from_dict({**base, "budgets": {"quick": {"only": ["zz"]}, "full": {}}}, "bad")


REPORT = """
sweeps:
  - {title: Return against colours, metric: max_return, xlabel: colours, tasks: {c1: 1, c3: 3}}
  - {title: Return against K, metric: max_return, xlabel: K, methods: {SePS K=1: 1, SePS K=3: 3}}
  - {title: Time against agents, metric: step_time, xlabel: agents, tasks: {c1: 10, c3: 30}}
step_times: {title: Time per step}
embeddings: {title: Encoder means, methods: [SePS]}
claims:
  - claim: FuPS+id deteriorates with three colours
    checks: [{below: [c3, FuPS+id], than: [c3, NoPS]}, {below: [c3, FuPS+id], than: [c1, FuPS+id]}]
  - claim: NoPS fails on c1
    checks: [{below: [c1, NoPS], than: [c1, FuPS+id]}]
  - claim: SePS is best or tied
    checks: [{best: SePS, tasks: [c1, k, missing]}]
  - claim: SePS needs half of NoPS's time
    checks: [{ratio: [c1, SePS], to: [c1, NoPS], metric: step_time, between: [0.4, 0.6]}]
  - claim: something on a task of another budget
    checks: [{at_least: [missing, SePS], than: [missing, NoPS]}]
  - claim: something on a run that has not finished
    checks: [{at_least: [c3, SePS], than: [c3, NoPS]}]
"""


@pytest.fixture(scope="module")
def fake(tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp("seps")
    runs = {
        ("c1", "NoPS"): {"final": [5.0, 5.0, 5.0]},
        ("c1", "FuPS+id"): {"final": [4.0, 5.0, 6.0]},
        ("c1", "SePS"): {"final": [5.5, 5.5, 5.5]},
        ("c3", "NoPS"): {"final": [5.0, 6.0, 7.0]},
        ("c3", "FuPS+id"): {"final": [1.0, 2.0, 3.0]},
        ("k", "SePS K=1"): {"final": [0.0, 1.0, 2.0]},
        ("k", "SePS K=3"): {"final": [3.0, 3.0, 3.0]},
        ("k", "SePS"): {"final": [3.0, 3.0, 3.0]},
        ("k", "NoPS"): {"final": [4.0, 4.0, 4.0]},
    }
    tasks = {"c1": "One colour", "c3": "Three colours", "k": "K sweep", "missing": "Not run"}
    path = fake_study(tmp_path / "study", runs, tasks, failed={("c3", "SePS"): "interrupted"})
    record = json.loads((path / "study.json").read_text())
    parsed = spec.from_dict(
        {"tasks": {t: {} for t in tasks}, "runs": [{"task": "c1", "preset": "p"}], "report": _yaml(REPORT)},
        "x",
    )
    record["report"] = {**record["report"], **parsed.report.record()}
    (path / "study.json").write_text(json.dumps(record))
    # Step times: NoPS 100 µs per step, SePS 50 µs (1e6 / env_steps_per_second).
    for label, rate in {"c1-nops": 10_000.0, "c1-seps": 20_000.0, "c3-nops": 5_000.0}.items():
        summary = json.loads((path / "runs" / label / "summary.json").read_text())
        summary["env_steps_per_second"] = rate
        (path / "runs" / label / "summary.json").write_text(json.dumps(summary))
    # seps.json of the two SePS runs: 6 agents in 2 types, m = 5 (PCA) and m = 2 (as they are).
    for label, m in (("c1-seps", 5), ("k-seps", 2)):
        means = [[float(t * 10 + i)] + [0.1 * i] * (m - 1) for t in (0, 1) for i in range(3)]
        seed = {"seed": 0, "k": 2, "ari": 1.0, "groups": [0, 0, 0, 1, 1, 1], "encoder_means": means}
        record = {"chosen_seed": 0, "agent_types": [0, 0, 0, 1, 1, 1], "seeds": [seed]}
        (path / "runs" / label / "seps.json").write_text(json.dumps(record))
    report.write(path)  # once for the tests below: the report's bootstrap and figures take seconds
    return path


def _yaml(text):
    import yaml

    return yaml.safe_load(text)


def _section(text, heading):
    return text.split(f"## {heading}\n", 1)[1].split("\n## ", 1)[0]


BASIS = " (quick budget, 400 steps per seed, 3 seeds)."
"""What each decided verdict of the fake quick study rests on (its runs: 3 seeds of 400 steps)."""


def test_claims_follow_from_the_runs_numbers(fake):
    text = (fake / "report.md").read_text()
    lines = _section(text, "Claims").splitlines()
    verdicts = [line for line in lines if line.startswith("- **")]
    assert verdicts == [
        # FuPS+id on 3 colours: 2 ± 0.816 against NoPS 6 ± 0.816 and FuPS+id on 1 colour 5 ± 0.816.
        "- **FuPS+id deteriorates with three colours**: the runs agree" + BASIS,
        # NoPS 5 ± 0 on c1 is not below FuPS+id 5 ± 0.816.
        "- **NoPS fails on c1**: the runs disagree" + BASIS,
        # SePS: best on c1 (5.5 against 5.0), behind NoPS on k (3 + 0 < 4); "missing" not run.
        "- **SePS is best or tied**: the runs disagree" + BASIS,
        "- **SePS needs half of NoPS's time**: the runs agree" + BASIS,
        "- **something on a task of another budget**: not run in this budget.",
        "- **something on a run that has not finished**: not computed yet (its runs have not finished).",
    ]
    body = "\n".join(lines)
    assert (
        "FuPS+id on Three colours 2.000 ± 0.816 is below (± 1 std ranges apart) NoPS on Three colours" in body
    )
    assert "SePS best or within one std of the best on 1 of 2 tasks" in body and "behind NoPS" in body
    assert "(not run: Not run)" in body
    assert "50.00 / 100.00 = 0.500, within [0.4, 0.6]" in body
    assert "SePS on Not run: not run in this budget" in body


def test_sweeps_step_times_and_embeddings_render(fake):
    text = (fake / "report.md").read_text()
    sweeps = _section(text, "Metrics against swept values")
    # Figure 4's analogue: one line per method, a row per colour count.
    assert "| colours | NoPS | FuPS+id | SePS |" in sweeps
    assert "| 1 | 5.000 ± 0.000 | 5.000 ± 0.816 | 5.500 ± 0.000 |" in sweeps
    assert "| 3 | 6.000 ± 0.816 | 2.000 ± 0.816 | – |" in sweeps
    # Figure 7's analogue: x per method, one line per task.
    assert "| K | K sweep |" in sweeps
    assert "| 1 | 1.000 ± 0.816 |" in sweeps and "| 3 | 3.000 ± 0.000 |" in sweeps
    # Time per step (1e6 / env_steps_per_second): NoPS 100 µs, FuPS+id 1,000 (the fake runs' 1000/s).
    assert "| 10 | 100.00 ± 0.000 | 1,000 ± 0.000 | 50.00 ± 0.000 |" in sweeps
    times = _section(text, "Wall time per environment step")
    assert "NoPS 200.00 µs over 3 tasks" in times  # c1 100, c3 200, k 1,000 µs: the median
    assert "SePS 525.00 µs over 2 tasks" in times  # c1 50, k 1,000 µs
    assert "K = 2, ARI 1.000" in _section(text, "SePS encoder means")
    figures = sorted(p.name for p in (fake / "figures").iterdir())
    assert {"embeddings.png", "step-times.png"} <= set(figures)
    assert sum(name.startswith("sweep-") for name in figures) == 3
    for name in figures:
        assert (fake / "figures" / name).read_bytes()[:4] == b"\x89PNG"


def test_pca_reduces_encoder_means_to_two_dimensions():
    import numpy as np

    means = np.array([[0.0, 0, 0, 0], [0.1, 0, 0, 0], [5.0, 5, 0, 0], [5.1, 5, 0, 0]])
    points, note = panels.to_2d(means)
    assert points.shape == (4, 2) and "100% of the variance" in note
    # The two groups stay apart along the first component, members together.
    assert abs(points[0, 0] - points[1, 0]) < 0.2 < abs(points[0, 0] - points[2, 0])
    same, _ = panels.to_2d(means[:, :2])
    assert np.array_equal(same, means[:, :2])


def test_a_claim_with_no_computable_check_is_not_run_or_pending():
    outcome = claims.Outcome(None, "x")
    assert claims.verdict([outcome]) == claims.NOT_RUN
    assert claims.verdict([outcome, claims.Outcome(True, "y")]) == claims.AGREES
    assert claims.verdict([outcome, claims.Outcome(None, "w", pending=True)]) == claims.PENDING
    assert claims.verdict([claims.Outcome(False, "z"), claims.Outcome(True, "y")]) == claims.DISAGREES
