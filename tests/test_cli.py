import json

import pytest

from marlax.cli import main
from tests.experiment.tiny import TINY


def run_cli(capsys, *args):
    code = main(list(args))
    out = capsys.readouterr()
    return code, out.out, out.err


def sets(overrides):
    return [arg for o in overrides for arg in ("--set", o)]


def test_envs_and_presets_list(capsys):
    code, out, _ = run_cli(capsys, "envs")
    assert code == 0 and "simple_spread-v3" in out
    code, out, _ = run_cli(capsys, "presets")
    assert code == 0 and "ippo_spread" in out
    code, out, _ = run_cli(capsys, "envs", "--options", "simple_spread-v3")
    assert code == 0 and "num_agents" in out


def test_envs_options_show_what_each_option_means(capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "200")  # one table row per option
    code, out, _ = run_cli(capsys, "envs", "--options", "lbf-v0")
    row = next(line for line in out.splitlines() if " sight " in line)
    assert code == 0 and "view radius in cells; 0 means the whole grid" in row and "description" in out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["train", "ippo_sprad"], "did you mean: ippo_spread"),
        (["train", "--set", "env.id=simple_spred-v3"], "did you mean: simple_spread-v3"),
        (["train", "--set", "algo.lrr=3"], "did you mean: lr"),
        (["train", "--set", "algo.lr=abc"], "expected a number"),
        (["train", "--set", "train.seeds=0"], "train.seeds must be >= 1"),
        (["train", "--set", "train.xla_options={fast: true}"], "'fast': True is not an XLA option"),
        (["train", "--seeds", "-1"], "train.seeds must be >= 1"),
        (["eval", "/nonexistent/run"], "does not exist"),
        (["envs", "--options", "nope-v0"], "unknown environment"),
        (["train", "--bogus"], "No such option: --bogus"),
        (["train", "--seeds", "two"], "Invalid value for '--seeds'"),
        (["eval"], "Missing argument"),
        (["nosuch"], "No such command"),
        (["train", "--run-dir", "/proc/marlax-run"], "cannot create the run directory"),
        (["export", "/nonexistent/run", "--out", "/tmp/marlax-export"], "does not exist"),
        (["deploy", "arena", "--config", "/nonexistent/fleet.yaml"], "cannot read"),
        (["deploy", "tracker", "--config", "/nonexistent/fleet.yaml"], "cannot read"),
        (["deploy", "robot", "--config", "/nonexistent/fleet.yaml", "--name", "robot0"], "cannot read"),
        (["deploy", "broker", "--config", "/nonexistent/fleet.yaml"], "cannot read"),
        (["deploy", "demo", "--policy", "dqn"], "unknown policy family 'dqn'; allowed: maac, ppo"),
        (["deploy", "demo", "--loss", "0.95"], "Invalid value for '--loss'"),
        (["deploy", "robot", "--config", "x.yaml"], "Missing option '--name'"),
    ],
)
def test_bad_input_is_one_line_and_exit_code_2(capsys, args, message):
    code, _, err = run_cli(capsys, *args)
    assert code == 2
    assert message in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_xla_options_reach_the_training_program(capsys, tmp_path):
    """``train.xla_options`` go to XLA with the chunk program: one XLA does not know is refused in
    one line when the program compiles."""
    overrides = [*TINY, "train.xla_options={xla_no_such_option: 1}"]
    code, _, err = run_cli(capsys, "train", "--run-dir", str(tmp_path / "run"), "--quiet", *sets(overrides))
    assert code == 2 and "No such compile option: 'xla_no_such_option'" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_not_a_run_directory_and_nothing_is_overwritten(capsys, tmp_path):
    folder = tmp_path / "notes"
    folder.mkdir()
    (folder / "keep.txt").write_text("precious")
    code, _, err = run_cli(capsys, "eval", str(folder))
    assert code == 2 and "not a marlax run directory" in err
    code, _, err = run_cli(capsys, "train", str(folder))
    assert code == 2 and "not a marlax run directory" in err
    code, _, err = run_cli(capsys, "train", "--run-dir", str(folder), *sets(TINY))
    assert code == 2 and "not empty" in err
    assert (folder / "keep.txt").read_text() == "precious" and sorted(p.name for p in folder.iterdir()) == [
        "keep.txt"
    ]


def test_train_eval_render_resume(capsys, tmp_path):
    run = tmp_path / "run"
    code, out, _ = run_cli(capsys, "train", "--run-dir", str(run), "--seeds", "2", "--quiet", *sets(TINY))
    assert code == 0, out
    assert "uniform random policy" in out
    summary = json.loads((run / "summary.json").read_text())
    assert summary["finished"] and summary["seeds"] == 2
    # As many episodes as the run evaluated (TINY): the evaluators its training compiled are reused.
    code, out, _ = run_cli(capsys, "eval", str(run), "--episodes", "4")
    assert code == 0 and set(json.loads(out)) == {"sample", "random", "sharing"}
    assert json.loads(out)["sharing"] == {"scheme": "full", "groups": [0, 0, 0]}
    code, out, _ = run_cli(capsys, "render", str(run), "--gif")
    assert code == 0 and (run / "videos" / "episode.gif").stat().st_size > 1000
    code, _, err = run_cli(capsys, "train", str(run), "--set", "algo.lr=1")
    assert code == 2 and "resumed with its own config" in err
    metrics = (run / "metrics.csv").read_text()
    code, out, _ = run_cli(capsys, "train", str(run), "--quiet")
    assert code == 0 and (run / "metrics.csv").read_text() == metrics
    code, _, err = run_cli(capsys, "train", "--run-dir", str(run), *sets(TINY))
    assert code == 2 and "already holds a run" in err


def test_a_run_that_does_not_fit_its_config_is_a_one_line_error(capsys, tmp_path):
    """A checkpoint written for other shapes (another config, an older marlax) and a config.yaml that
    is not YAML are refused in one line, with exit code 2, and leave the run as it was."""
    run = tmp_path / "run"
    # Two seeds, as in test_train_eval_render_resume: the same programs, from the compilation cache.
    code, out, _ = run_cli(capsys, "train", "--run-dir", str(run), "--seeds", "2", "--quiet", *sets(TINY))
    assert code == 0, out
    config = run / "config.yaml"
    text = config.read_text()
    assert "- 16\n" in text
    config.write_text(text.replace("- 16\n", "- 8\n", 1))  # the actor's width, as if edited
    checkpoints = sorted(p.name for p in (run / "checkpoints").iterdir())
    for command in ("eval", "train"):
        code, _, err = run_cli(capsys, command, str(run))
        assert code == 2 and "does not fit this run's config" in err and "Traceback" not in err
        assert len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == checkpoints
    config.write_text("network: [\n")
    code, _, err = run_cli(capsys, "eval", str(run))
    assert code == 2 and "is not valid YAML" in err
