"""The reproduce, sweep and report commands, registered on the marlax app as marlax/cli.py does.

Errors go through ``marlax.cli.main`` (one line, exit 2); exit statuses of commands that end
with ``typer.Exit`` are read from typer's test runner, which runs the app as the shell does.
"""

import json
import sys

import pytest
import typer
from typer.testing import CliRunner

import marlax.cli
from marlax.experiment import runner
from marlax.studies.cli import register
from tests.analysis.fake_runs import fake_run, fake_study


@pytest.fixture
def app():
    app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
    register(app)
    return app


@pytest.fixture
def main(monkeypatch, app):
    monkeypatch.setattr(marlax.cli, "app", app)
    return marlax.cli.main


@pytest.fixture
def shell(app):
    """``(exit status, output)`` of the app run as a shell command."""

    def invoke(args):
        result = CliRunner().invoke(app, args)
        return result.exit_code, result.output

    return invoke


@pytest.fixture
def fake_training(monkeypatch):
    """runner.train writes a finished run with known metrics instead of training."""
    trained = []

    def train(config, run, preset, **kwargs):
        trained.append(run.path.name)
        if config.algo.lr > 0.5:
            raise runner.TrainingDiverged("value_loss became non-finite at update 2 (seed index 0); stopped")
        fake_run(run.path, final=[float(config.train.seeds)] * config.train.seeds, curve={64: [0.0] * 2})
        return run.read_json("summary.json")

    monkeypatch.setattr(runner, "train", train)
    return trained


def test_list_shows_studies_with_their_quick_budget_times(main, capsys):
    assert main(["reproduce", "--list"]) == 0
    out = capsys.readouterr().out
    assert "baselines: IPPO and MAPPO" in out
    assert "  quick: 8 runs x 3 seeds, " in out and "(stated: under 20 min on a 2-core CPU)" in out
    assert "  full: 8 runs x 10 seeds, 1,599,938,560 env steps" in out


def test_usage_errors_are_one_line(main, capsys, tmp_path, monkeypatch):
    assert main(["reproduce"]) == 2
    assert main(["reproduce", "baselines", "--executor", "slurm", "--out", str(tmp_path / "a")]) == 2
    assert main(["sweep", "ippo_spread"]) == 2
    assert main(["sweep", "ippo_spread", "--grid", "sharing.scheme"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 4 and all(line.startswith("error: ") for line in err)
    assert "--executor 'slurm' is not one of local, ray" in err[1]
    monkeypatch.setitem(sys.modules, "ray", None)  # as if the extra were not installed
    assert main(["reproduce", "baselines", "--quick", "--executor", "ray", "--out", str(tmp_path / "b")]) == 2
    assert capsys.readouterr().err.strip() == 'error: the Ray executor needs Ray: pip install "marlax[ray]"'
    assert not (tmp_path / "b").exists()


def test_sweep_runs_a_grid_and_reports_it(shell, tmp_path, fake_training):
    out = tmp_path / "sweep"
    args = ["sweep", "ippo_spread", "--grid", "sharing.scheme=none,full", "--grid", "algo.lr=1e-3,0.9"]
    code, output = shell([*args, "--seeds", "2", "--out", str(out), "--quiet"])
    assert code == 1  # the lr=0.9 runs diverge
    assert "sweep-ippo_spread (sweep-ippo_spread budget): 4 runs x 2 seeds" in output
    assert "2 of 4 runs did not finish" in output and "value_loss became non-finite" in output
    jobs = json.loads((out / "study.json").read_text())["jobs"]
    assert [j["method"] for j in jobs] == [
        "sharing.scheme=none algo.lr=1e-3",
        "sharing.scheme=none algo.lr=0.9",
        "sharing.scheme=full algo.lr=1e-3",
        "sharing.scheme=full algo.lr=0.9",
    ]
    assert len(fake_training) == 4
    text = (out / "report.md").read_text()
    assert "| ippo_spread | sharing.scheme=full algo.lr=1e-3 | 2 | **2.000 ± 0.000** |" in text
    # The same command again trains only the failed runs (they fail the same way).
    assert shell([*args, "--seeds", "2", "--out", str(out), "--quiet"])[0] == 1
    assert len(fake_training) == 6


def test_reproduce_a_study_file(shell, tmp_path, fake_training):
    study = tmp_path / "mine.yaml"
    study.write_text(
        "# a study file\nseeds: 2\ntasks: {spread: {title: Spread}}\n"
        "runs: [{task: spread, method: IPPO, preset: ippo_spread, grid: {sharing.scheme: [none, full]}}]\n"
    )
    code, output = shell(["reproduce", str(study), "--out", str(tmp_path / "out"), "--quiet"])
    assert code == 0, output
    assert "mine (mine budget): 2 runs x 2 seeds" in output and "report: " in output
    assert (tmp_path / "out" / "runs" / "spread-ippo-sharing.scheme-none" / "summary.json").is_file()


def test_report_command(main, capsys, tmp_path):
    fake_study(tmp_path / "s", {("a", "M"): {"final": [1.0, 2.0]}}, {"a": "Task A"})
    assert main(["report", str(tmp_path / "s")]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {tmp_path / 's' / 'report.md'}"
    assert main(["report", str(tmp_path / "missing")]) == 2


def test_a_named_budget_trains_its_runs_and_the_report_says_what_it_changes(shell, tmp_path, fake_training):
    study = tmp_path / "mine.yaml"
    study.write_text(
        "# a study file\nseeds: 2\ntasks: {spread: {title: Spread}, lbf: {title: LBF}}\n"
        "runs: [{task: spread, method: IPPO, preset: ippo_spread},\n"
        "       {task: lbf, method: IPPO, preset: ippo_lbf_8x8_2p_3f}]\n"
        "budgets:\n  full: {}\n  quick: {seeds: 1}\n"
        "  short: {description: lbf only and shorter, only: [lbf], tasks: {lbf: [train.total_steps=4096]}}\n"
    )
    args = ["reproduce", str(study), "--budget", "short", "--out", str(tmp_path / "o"), "--quiet"]
    code, output = shell(args)
    assert code == 0, output
    assert "mine (short budget): 1 runs x 2 seeds, 8,192 environment steps" in output
    assert fake_training == ["lbf-ippo"]
    text = (tmp_path / "o" / "report.md").read_text()
    assert "Budget: **short** (lbf only and shorter). Against the full (paper's) budget it changes:" in text
    assert "- train.total_steps: 1,000,000 -> 4096 (lbf)" in text
    assert "- runs: 2 -> 1 (tasks left out: spread)" in text


def test_budget_errors_are_one_line(main, capsys, tmp_path):
    assert main(["reproduce", "baselines", "--budget", "huge", "--out", str(tmp_path / "a")]) == 2
    assert main(["reproduce", "baselines", "--quick", "--budget", "full", "--out", str(tmp_path / "b")]) == 2
    study = tmp_path / "plain.yaml"
    study.write_text("# plain\ntasks: {s: {title: S}}\nruns: [{task: s, method: M, preset: ippo_spread}]\n")
    assert main(["reproduce", str(study), "--quick", "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "error: study 'baselines' has no budget 'huge'; it has full, quick",
        "error: --quick and --budget full name two budgets; give one",
        "error: study 'plain' has no budgets; drop --quick and --budget",
    ]
    assert not any((tmp_path / name).exists() for name in "abc")
