"""The report options ``training`` (metrics.csv columns against env steps) and ``episodes`` (an
episode of a trained run as a GIF and a trajectory figure), and their validation."""

import json
import shutil

import imageio.v3 as iio
import numpy as np
import pytest

from marlax.analysis import figures, metrics, report, training
from marlax.errors import MarlaxError
from marlax.experiment import runner
from marlax.experiment.rundir import RunDir
from marlax.studies import spec
from tests.analysis.fake_runs import fake_run, fake_study

PNG = b"\x89PNG\r\n\x1a\n"


def add_columns(path, columns):
    """Add ``metrics.csv`` columns to the fake run at ``path``: ``{name: f(seed, update)}``."""
    run = RunDir(path)
    rows = run.read_rows("metrics.csv")
    for row in rows:
        seed, update = int(row["seed"]), int(row["update"])
        row.update({name: f(seed, update) for name, f in columns.items()})
    run.write_rows("metrics.csv", rows)


def set_report(path, **options):
    record = json.loads((path / "study.json").read_text())
    record["report"].update(options)
    (path / "study.json").write_text(json.dumps(record))


def test_training_figures_draw_each_logged_column_per_method(tmp_path, monkeypatch):
    study = fake_study(
        tmp_path / "study",
        {
            ("a", "M1"): {"final": [1.0, 2.0]},
            ("a", "M2"): {"final": [0.0, 1.0]},
            ("b", "M1"): {"final": [3.0]},
        },
        {"a": "Task A", "b": "Task B"},
    )
    # M1 logs actor_loss = seed + update; M2 logs policy_loss; nobody logs predators_actor_loss.
    add_columns(study / "runs/a-m1", {"actor_loss": lambda s, u: s + u})
    add_columns(study / "runs/a-m2", {"policy_loss": lambda s, u: -u})
    set_report(
        study,
        training=[
            {"title": "Actor losses", "metrics": ["actor_loss", "policy_loss", "predators_actor_loss"]},
            {"title": "Returns", "metrics": ["episode_return"], "tasks": ["b"]},
            {"title": "Nobody logs it", "metrics": ["predators_actor_loss"]},
        ],
    )
    drawn = {}
    real = figures.learning_curves

    def spy(path, title, curves, palette, **kwargs):
        drawn[path.name] = curves
        real(path, title, curves, palette, **kwargs)

    monkeypatch.setattr(figures, "learning_curves", spy)
    text = report.write(study).read_text()
    assert "## Training metrics" in text and "### Actor losses: Task A" in text
    # One curve per (method, column) the run logged; colour by method, line style by column.
    curves = drawn["training-0-a.png"]
    assert [(c.method, c.label, c.linestyle) for c in curves] == [
        ("M1", "M1: actor_loss", "-"),
        ("M2", "M2: policy_loss", "--"),
    ]
    # Values per seed and update: M1's seed 1 at update 3 is 1 + 3.
    np.testing.assert_array_equal(curves[0].steps, [100, 200, 300, 400])
    np.testing.assert_array_equal(curves[0].values, [[1, 2, 3, 4], [2, 3, 4, 5]])
    assert (
        "Not logged by the run, so not drawn: policy_loss (M1), predators_actor_loss (M1), actor_loss (M2), "
        "predators_actor_loss (M2)." in text
    )
    # Task B has no loss column at all: no figure; the second entry only draws task B.
    assert "training-0-b.png" not in drawn and set(drawn) >= {"training-1-b.png"}
    assert "training-1-a.png" not in drawn and not any(n.startswith("training-2") for n in drawn)
    assert "Nobody logs it" not in text
    assert (study / "figures/training-0-a.png").read_bytes()[:8] == PNG


def test_column_curve_skips_a_column_the_run_did_not_log(tmp_path):
    from marlax.analysis import metrics

    run = metrics.load(fake_run(tmp_path / "run", final=[1.0, 2.0]).path)
    assert training.column_curve(run, "actor_loss") is None
    steps, values = training.column_curve(run, "episode_return")
    np.testing.assert_allclose(values[1], [0.5, 1.0, 1.5, 2.0])


def study_dict(report_section):
    return {
        "tasks": {"a": {"title": "A"}},
        "runs": [{"task": "a", "method": "PPO", "preset": "ppo_coverage_5x5"}],
        "report": report_section,
    }


@pytest.mark.parametrize(
    "section, match",
    [
        ({"training": {"title": "x"}}, r"report.training must be a list"),
        ({"training": [{"title": "x", "metric": ["a"]}]}, r"unknown key 'metric' in report.training\[0\]"),
        ({"training": [{"title": "x"}]}, r"report.training\[0\] needs metrics"),
        ({"training": [{"metrics": "actor_loss"}]}, r"metrics must be a list of names"),
        ({"training": [{"metrics": ["l"], "tasks": ["b"]}]}, r"names task 'b', which is not a task"),
        ({"episodes": [{"task": "a"}]}, r"report.episodes\[0\] needs method"),
        ({"episodes": [{"task": "a", "method": "SAC"}]}, r"no run of method 'SAC' on task 'a'; it has PPO"),
        ({"episodes": [{"task": "b", "method": "PPO"}]}, r"names task 'b'"),
        ({"episodes": [{"task": "a", "method": "PPO", "seed": -1}]}, r"seed must be a seed index >= 0"),
        ({"episodes": [{"task": "a", "method": "PPO", "greedy": "yes"}]}, r"greedy must be true or false"),
        ({"episodes": [{"task": "a", "method": "PPO", "frames": 3}]}, r"unknown key 'frames'"),
    ],
)
def test_bad_training_and_episode_options_are_one_line_errors(section, match):
    with pytest.raises(MarlaxError, match=match) as err:
        spec.from_dict(study_dict(section), "bad")
    assert "\n" not in str(err.value)


def test_training_and_episode_options_parse_and_are_recorded():
    study = spec.from_dict(
        study_dict(
            {
                "training": [{"title": "Losses", "metrics": ["actor_loss"]}],
                "episodes": [{"task": "a", "method": "PPO", "greedy": True}],
            }
        ),
        "ok",
    )
    assert study.report.training == (spec.report_spec.Training("Losses", ("actor_loss",)),)
    assert study.report.episodes == (spec.report_spec.Episode("a", "PPO", "", True, 0),)
    record = study.report.record()
    assert record["training"] == [{"title": "Losses", "metrics": ["actor_loss"], "tasks": []}]
    assert record["episodes"] == [{"task": "a", "method": "PPO", "title": "", "greedy": True, "seed": 0}]


TINY_COVERAGE = [
    "algo.num_envs=2",
    "algo.num_steps=16",
    "algo.update_epochs=1",
    "algo.num_minibatches=1",
    "network.actor_hidden=[8]",
    "network.critic_hidden=[8]",
    "train.total_updates=2",
    "train.chunk_updates=2",
    "train.eval_episodes=2",
    "train.eval_greedy=true",
    "env.options.max_steps=8",
]


def test_episodes_render_a_trained_coverage_run_and_list_unfinished_ones(tmp_path):
    study = tmp_path / "study"
    config, preset = runner.resolve("ppo_coverage_5x5", TINY_COVERAGE, seeds=2)
    runner.train(config, RunDir(study / "runs/cov"), preset, progress=False, log=lambda _: None)
    RunDir(study / "runs/later").create({"preset": preset})  # started, never finished
    jobs = [
        {"label": "cov", "task": "coverage", "method": "PPO", "seeds": 2},
        {"label": "later", "task": "coverage", "method": "PPO big", "seeds": 1},
    ]
    record = {
        "name": "cov",
        "description": "a trained coverage run",
        "tasks": {"coverage": "Coverage 5x5"},
        "methods": ["PPO", "PPO big"],
        "jobs": jobs,
        "report": {
            "tables": [{"title": "Returns", "metrics": ["final_return"]}],
            "training": [{"title": "Losses", "metrics": ["policy_loss", "no_such_column"]}],
            "episodes": [
                {"task": "coverage", "method": "PPO", "title": "Five by five"},
                {"task": "coverage", "method": "PPO", "seed": 3},
                {"task": "coverage", "method": "PPO", "seed": "best", "title": "Best"},
                {"task": "coverage", "method": "PPO big"},
            ],
        },
    }
    (study / "study.json").write_text(json.dumps(record))
    text = report.write(study).read_text()
    assert "## Episodes" in text and "### Five by five" in text
    stem = "coverage-ppo-seed0-run-mode"
    gif = iio.imread(study / f"figures/episode-{stem}.gif")
    # One frame per state: the reset state and each step of an episode of at most 8 steps.
    steps = int(text.split("One episode: ")[1].split(" steps")[0])
    assert 1 <= steps <= 8 and gif.shape[0] == steps + 1
    assert "greedy actions" in text  # the run evaluated greedily, so its episode is greedy
    assert (study / f"figures/trajectory-{stem}.png").read_bytes()[:8] == PNG
    assert f"![Five by five: trajectories](figures/trajectory-{stem}.png)" in text
    assert "seed index 3 is out of range; the run has 2 seeds" in text
    finals = metrics.per_seed(metrics.load(study / "runs/cov"), "final_return")
    best = max(sorted(finals), key=lambda s: finals[s])
    best_text = text.split("### Best", 1)[1]
    assert f"seed index {best}, the best final evaluation return of 2 seeds" in best_text
    assert (study / "figures/episode-coverage-ppo-seedbest-run-mode.gif").is_file()
    assert "- PPO big on Coverage 5x5: not rendered: the run is not finished." in text
    # The trained run's metrics.csv has policy_loss; the absent column is listed, not drawn.
    assert "### Losses: Coverage 5x5" in text and "no_such_column (PPO)" in text
    # Kept without checkpoints (as docs/results/ keeps studies), the page comes out the same from the
    # markdown each rendered entry stored beside its figures; an entry with nothing stored says so.
    shutil.rmtree(study / "runs/cov/checkpoints")
    assert report.write(study).read_text() == text
    (study / f"figures/episode-{stem}.json").unlink()
    again = report.write(study).read_text()
    note = "- Five by five: not rendered: the run keeps no checkpoints, and no earlier report stored it."
    assert note in again
