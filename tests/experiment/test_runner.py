import collections
import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

from marlax.algos.actor_critic import ActorCritic
from marlax.experiment import runner
from marlax.experiment.rundir import METRICS, RunDir
from tests.experiment.tiny import TINY
from tests.xla_flags import with_devices


def train(tmp_path, name, overrides=(), **kwargs):
    config, preset = runner.resolve(None, TINY + list(overrides), seeds=2)
    run = RunDir(tmp_path / name)
    summary = runner.train(config, run, preset, progress=False, log=lambda _: None, **kwargs)
    return run, summary


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """One finished :data:`TINY` run of 2 seeds, shared by the tests that only read it."""
    return train(tmp_path_factory.mktemp("tiny"), "run")


def test_same_seed_gives_identical_metrics(tmp_path, tiny_run):
    a, _ = tiny_run
    b, _ = train(tmp_path, "b")
    assert (a.path / METRICS).read_text() == (b.path / METRICS).read_text()
    c, _ = train(tmp_path, "c", ["train.seed=5"])
    assert (a.path / METRICS).read_text() != (c.path / METRICS).read_text()


@pytest.mark.parametrize("extra", [[], ["network.actor_gru=8"]], ids=["feedforward", "recurrent"])
def test_resumed_run_equals_uninterrupted_run(tmp_path, extra, request):
    # The feedforward run is the shared TINY run (the same config, trained from scratch).
    full, summary = train(tmp_path, "full", extra) if extra else request.getfixturevalue("tiny_run")
    assert summary["finished"]
    part, partial = train(tmp_path, "part", extra, stop_after_chunks=1)
    assert not partial["finished"]
    rows = part.read_rows(METRICS)
    assert {int(r["update"]) for r in rows} == {1, 2}
    # Resume in a fresh process state: config comes from the run directory.
    config, preset = runner.resolve(None, TINY + extra, seeds=2)
    resumed = runner.train(config, part, preset, progress=False, log=lambda _: None)
    assert resumed["finished"]
    assert (full.path / METRICS).read_text() == (part.path / METRICS).read_text()
    assert resumed["eval_return_mean"] == pytest.approx(summary["eval_return_mean"])
    # A finished run asked to train again changes nothing.
    before = (part.path / METRICS).read_text()
    again = runner.train(config, part, preset, progress=False, log=lambda _: None)
    assert again["finished"] and (part.path / METRICS).read_text() == before


def test_run_directory_contents(tiny_run):
    run, summary = tiny_run
    for name in ("config.yaml", "metrics.csv", "eval.csv", "summary.json", "plots/learning_curve.png"):
        assert (run.path / name).is_file(), name
    assert list(run.checkpoints.iterdir())
    modes = {r["mode"] for r in run.read_rows("eval.csv")}
    assert modes == {"sample", "random"}
    assert summary["seeds"] == 2 and len(summary["eval_return_per_seed"]) == 2
    assert np.isfinite(summary["random_return_mean"])


def test_nan_stops_the_run_and_keeps_the_last_good_checkpoint(tmp_path, monkeypatch):
    original = ActorCritic.update

    def poisoned(self, state):
        state, metrics = original(self, state)
        metrics["policy_loss"] = jnp.where(state.update > 2, jnp.nan, metrics["policy_loss"])
        return state, metrics

    monkeypatch.setattr(ActorCritic, "update", poisoned)
    # A learner of this config built before the patch would not see it, and one built under it
    # must not outlive the test: the process's kept learners are this test's own.
    monkeypatch.setattr(runner, "_LEARNERS", collections.OrderedDict())
    config, preset = runner.resolve(None, TINY, seeds=2)
    run = RunDir(tmp_path / "nan")
    with pytest.raises(runner.TrainingDiverged, match="policy_loss became non-finite at update 3"):
        runner.train(config, run, preset, progress=False, log=lambda _: None)
    assert runner.Checkpoints(run.checkpoints).latest() == 2
    assert max(int(r["update"]) for r in run.read_rows(METRICS)) == 2


TWO_DEVICES = """
import sys
import numpy as np
from marlax.experiment import runner
from marlax.experiment.rundir import RunDir
from tests.experiment.tiny import TINY
import jax
assert len(jax.devices()) == 2
# The compilation cache lets each training below reuse the compilation checked or trained before it.
jax.config.update("jax_compilation_cache_dir", sys.argv[1] + "/xla")
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
quiet = dict(progress=False, log=lambda _: None)
for seeds in (2, 4):  # sharded: one seed per device (not vmapped), then two per device (vmapped)
    config, preset = runner.resolve(None, TINY, seeds=seeds)
    compiled = runner.compile_learner(config)
    assert compiled.slots == seeds
    # Each device trains its own seeds: nothing crosses devices inside the chunk.
    spec = compiled.state_spec(runner.seed_keys(config, slots=compiled.slots))
    hlo = compiled.chunk.lower(spec, np.int32(2)).compile().as_text()
    assert "all-reduce" not in hlo and "all-gather" not in hlo and "collective-permute" not in hlo
    runner.train(config, RunDir(f"{sys.argv[1]}/sharded/{seeds}"), preset, **quiet)
for seeds in (1, 3):  # data-parallel: one seed (not vmapped), then 3 (vmapped)
    config, preset = runner.resolve(None, TINY, seeds=seeds)
    compiled = runner.compile_learner(config)
    assert compiled.learner.data_shards == 2 and compiled.slots == config.train.seeds
    out = f"{sys.argv[1]}/data_parallel/{seeds}"
    runner.train(config, RunDir(out + "/full"), preset, **quiet)
    runner.train(config, RunDir(out + "/part"), preset, stop_after_chunks=1, **quiet)
    runner.train(config, RunDir(out + "/part"), preset, **quiet)
# The backward curriculum, one seed data-parallel: its level counts both shards' episodes.
from marlax.experiment.demos import record
demos = f"{sys.argv[1]}/lbf.npz"
record("lbf-v0", "script", 8, demos, ["size=5", "num_food=1", "max_steps=10"])
world = ["env.id=lbf-v0", "env.options={size: 5, num_food: 1, max_steps: 10}"]
rule = [f"curriculum.demos={demos}", "curriculum.min_episodes=4", "curriculum.threshold=0.3"]
config, preset = runner.resolve(None, TINY + world + rule, seeds=1)
assert runner.compile_learner(config).learner.data_shards == 2
out = f"{sys.argv[1]}/curriculum"
runner.train(config, RunDir(out + "/full"), preset, **quiet)
runner.train(config, RunDir(out + "/part"), preset, stop_after_chunks=1, **quiet)
runner.train(config, RunDir(out + "/part"), preset, **quiet)
"""


@pytest.fixture(scope="session")
def two_devices(tmp_path_factory, request):
    """The runs of :data:`TWO_DEVICES`, trained in one process with 2 host devices: the tests
    below read them (one subprocess pays JAX's start-up once, not once per test), and pytest-xdist
    workers share them through a lock, so they are trained once however the tests are spread."""
    import os
    import pathlib
    import shutil
    import subprocess
    import sys

    from tests.session_dir import session_dir

    root = pathlib.Path(__file__).parents[2]
    with session_dir(tmp_path_factory, request, "two-devices") as out:
        if not (out / "done").is_file():
            shutil.rmtree(out, ignore_errors=True)  # what a failed attempt left
            out.mkdir()
            env = {**os.environ, "XLA_FLAGS": with_devices(2), "PYTHONPATH": str(root)}
            args = [sys.executable, "-c", TWO_DEVICES, str(out)]
            subprocess.run(args, check=True, env=env, cwd=root, timeout=600)
            (out / "done").write_text("")
    return out


def test_seeds_sharded_over_host_devices_match_one_device(tmp_path, tiny_run, two_devices):
    """Seeds sharded over 2 host devices (one or two each) give the 1-device metrics (seed ``s``
    trains alike whatever the number of seeds beside it)."""
    # The 1-device reference of seeds 0-3: the shared 2-seed run, and a 2-seed run from seed 2
    # (slot ``s`` of a run from seed ``k`` trains with ``PRNGKey(k + s)``, as seed ``k + s`` does).
    # Both are the 2-seed vmapped program, so no 4-seed program compiles for the reference.
    first, _ = tiny_run
    second, _ = train(tmp_path, "from2", ["train.seed=2"])
    rows_one = first.read_rows(METRICS) + second.read_rows(METRICS)
    assert {int(r["seed"]) for r in rows_one} == {0, 1, 2, 3}
    by_seed = lambda r: (int(r["seed"]), int(r["update"]))  # noqa: E731
    num_updates = runner.resolve(None, TINY, seeds=2)[0].num_updates
    for seeds in (2, 4):
        rows_two = sorted(RunDir(two_devices / "sharded" / str(seeds)).read_rows(METRICS), key=by_seed)
        assert len(rows_two) == seeds * num_updates
        mine = sorted((r for r in rows_one if int(r["seed"]) < seeds), key=by_seed)
        for a, b in zip(mine, rows_two, strict=True):
            assert a.keys() == b.keys()
            np.testing.assert_allclose(
                [float(a[k]) for k in a], [float(b[k]) for k in b], rtol=1e-4, atol=1e-6
            )


def test_uneven_seeds_train_data_parallel_over_host_devices_and_resume_exactly(two_devices):
    """One seed, or 3 on 2 devices, split their environments over the devices (no padding slots)."""
    for seeds in (1, 3):
        out = two_devices / "data_parallel" / str(seeds)
        full = (out / "full" / METRICS).read_text()
        assert full == (out / "part" / METRICS).read_text()
        rows = RunDir(out / "full").read_rows(METRICS)
        assert all(np.isfinite(float(r["policy_loss"])) for r in rows)
        assert len(rows) == seeds * 6 and {int(r["seed"]) for r in rows} == set(range(seeds))
        losses = {int(r["seed"]): r["policy_loss"] for r in rows if int(r["update"]) == 6}
        assert len(set(losses.values())) == seeds  # every seed its own run
        assert int(rows[-1]["env_steps"]) == 384  # both shards' environments are counted


def test_the_curriculum_trains_data_parallel_and_resumes_exactly(two_devices):
    """One seed under the backward curriculum, its environments split over 2 devices (the level
    rule sums both shards' episode counts): its metrics, and those after a resume, are the same."""
    out = two_devices / "curriculum"
    full = (out / "full" / METRICS).read_text()
    assert full == (out / "part" / METRICS).read_text()
    rows = RunDir(out / "full").read_rows(METRICS)
    assert {"curriculum_level", "forward_share", "dist2goal"} <= set(rows[0])
    assert all(0.0 <= float(r["forward_share"]) <= 1.0 for r in rows)
    assert int(rows[-1]["env_steps"]) == 384  # both shards' environments are counted


RECURRENT_INIT = """
import jax
from marlax.experiment import runner
from tests.experiment.tiny import TINY
overrides = TINY + ["network.actor_gru=64", "network.actor_hidden=[64,64]", "network.critic_hidden=[64,64]"]
config, _ = runner.resolve(None, overrides, seeds=3)
compiled = runner.compile_learner(config)
state = jax.block_until_ready(compiled.start(runner.seed_keys(config, slots=compiled.slots)))
assert state.carry.shape == (3, 4, 3, 64)
"""


def test_three_recurrent_seeds_initialise_on_one_device():
    """Vmapping this initialisation over 3 seeds hung XLA:CPU; seeds are initialised one by one."""
    import os
    import pathlib
    import subprocess
    import sys

    root = pathlib.Path(__file__).parents[2]
    env = {**os.environ, "XLA_FLAGS": with_devices(1), "PYTHONPATH": str(root)}
    subprocess.run([sys.executable, "-c", RECURRENT_INIT], check=True, env=env, cwd=root, timeout=120)


def test_a_run_that_diverges_before_its_first_checkpoint_says_nothing_was_kept(tmp_path):
    # Two seeds, as the other tests here: the initialisation and evaluators come from the compilation
    # cache and only the chunk, with its other learning rate, compiles (seed 0 trains alike beside
    # another seed; one-seed programs are trained by the data-parallel and the learners' tests).
    config, preset = runner.resolve(None, TINY + ["algo.lr=1e38", "algo.max_grad_norm=1e30"], seeds=2)
    run = RunDir(tmp_path / "nan")
    with pytest.raises(runner.TrainingDiverged, match="no checkpoint had been written yet, so none is kept"):
        runner.train(config, run, preset, progress=False, log=lambda _: None)
    assert runner.Checkpoints(run.checkpoints).latest() is None


@pytest.fixture(scope="module")
def periodic(tmp_path_factory):
    """A run evaluated every 2 updates, and one interrupted after 2 chunks and resumed that also logs
    to TensorBoard (which changes nothing it trains or evaluates), for the two tests below."""
    tmp_path = tmp_path_factory.mktemp("periodic")
    extra = ["train.eval_every=2"]
    full, _ = train(tmp_path, "full", extra)
    extra = [*extra, "train.tensorboard=true"]
    part, _ = train(tmp_path, "part", extra, stop_after_chunks=2)
    config, preset = runner.resolve(None, TINY + extra, seeds=2)
    runner.train(config, part, preset, progress=False, log=lambda _: None)
    return full, part


def test_periodic_evaluation_is_logged_and_resumes_exactly(periodic):
    full, part = periodic
    rows = full.read_rows("eval.csv")
    during = [r for r in rows if r["phase"] == "train"]
    assert sorted({int(r["update"]) for r in during}) == [2, 4]  # the final evaluation covers update 6
    assert {int(r["env_steps"]) for r in during} == {128, 256}
    assert {r["mode"] for r in rows if r["phase"] == "final"} == {"sample", "random"}
    assert (full.path / "eval.csv").read_text() == (part.path / "eval.csv").read_text()


def tensorboard_scalars(logdir):
    """``[(file, tag, step, value, purge_step)]`` of every event file under ``logdir`` (TFRecord framing:
    8-byte length, 4-byte crc, payload, 4-byte crc)."""
    import struct

    from tensorboardX.proto import event_pb2

    out = []
    for path in sorted(logdir.iterdir()):
        data, at = path.read_bytes(), 0
        while at < len(data):
            (length,) = struct.unpack("<Q", data[at : at + 8])
            event = event_pb2.Event.FromString(data[at + 12 : at + 12 + length])
            at += 12 + length + 4
            if event.HasField("session_log"):
                out.append((path.name, None, event.step, None, event.step))
            for value in event.summary.value:
                out.append((path.name, value.tag, event.step, value.simple_value, None))
    return out


def test_tensorboard_logs_seed_means_and_a_resumed_run_purges_what_followed_its_checkpoint(periodic):
    _, part = periodic
    events = tensorboard_scalars(part.path / "tensorboard")
    files = sorted({e[0] for e in events})
    assert len(files) == 2  # the interrupted process's and the resumed one's
    # The resumed writer marks everything after the last checkpoint (update 4, 256 steps) as purged.
    assert [e[4] for e in events if e[0] == files[1] and e[4] is not None] == [257]
    rows = part.read_rows(METRICS)
    logged = {e[2]: e[3] for e in events if e[1] == "train/episode_return"}
    expected = {}
    for steps in {int(r["env_steps"]) for r in rows}:
        values = [float(r["episode_return"]) for r in rows if int(r["env_steps"]) == steps]
        if np.isfinite(values).all():  # no episode ended yet: nan, not logged
            expected[steps] = np.mean(values)
    assert len(expected) >= 3 and logged == pytest.approx(expected, rel=1e-6)
    evals = {(e[1], e[2]) for e in events if e[1] and e[1].startswith("eval/")}
    assert {("eval/sample/return_mean", 128), ("eval/sample/return_mean", 256)} <= evals
    assert ("eval/random/return_mean", 384) in evals  # the final evaluation


def test_a_config_built_again_in_the_process_reuses_its_learner(tmp_path):
    """Building only wraps functions in ``jax.jit`` (nothing traces), so this test is cheap; a file
    the config names is part of the key, so rewriting it builds again."""
    config, _ = runner.resolve(None, TINY, seeds=2)
    first = runner.compile_learner(config)
    assert runner.compile_learner(runner.resolve(None, TINY, seeds=2)[0]) is first
    assert runner.compile_learner(config, chunk_updates=1) is not first
    other, _ = runner.resolve(None, [*TINY, "train.seed=7"], seeds=2)
    assert runner.compile_learner(other) is not first
    assert runner.build_compiled(config) is not first  # always a fresh build
    demos = tmp_path / "demos.npz"
    demos.write_text("a")
    named = dataclasses.replace(config, curriculum=dataclasses.replace(config.curriculum, demos=str(demos)))
    key = runner.learner_key(named)
    assert runner.learner_key(named) == key != runner.learner_key(config)
    demos.write_text("bb")
    assert runner.learner_key(named) != key


def test_log_every_writes_block_rows_that_end_at_multiples_and_chunk_ends():
    config, _ = runner.resolve(None, [*TINY, "train.log_every=3"], seeds=1)
    metrics = {  # one seed, a chunk of updates 5-9
        "env_steps": np.array([[50, 60, 70, 80, 90]]),
        "episodes": np.array([[0.0, 2.0, 1.0, 0.0, 3.0]]),
        "episode_return": np.array([[np.nan, 4.0, 1.0, np.nan, 2.0]]),
        "policy_loss": np.array([[1.0, 2.0, 3.0, 4.0, 5.0]]),
    }
    first, second = runner.metric_rows(config, metrics, 4)
    assert (first["update"], first["env_steps"], first["episodes"]) == (6, 60, 2.0)
    assert first["episode_return"] == 4.0 and first["policy_loss"] == 1.5
    assert (second["update"], second["env_steps"], second["episodes"]) == (9, 90, 4.0)
    assert second["episode_return"] == (1.0 + 3 * 2.0) / 4 and second["policy_loss"] == 4.0
    none_ended = {k: v[:, :1] for k, v in metrics.items()}
    (only,) = runner.metric_rows(config, none_ended, 4)  # the chunk's end closes the block
    assert only["update"] == 5 and np.isnan(only["episode_return"])
    every, _ = runner.resolve(None, TINY, seeds=1)
    rows = runner.metric_rows(every, metrics, 4)
    assert [r["update"] for r in rows] == [5, 6, 7, 8, 9] and rows[2]["policy_loss"] == 3.0
