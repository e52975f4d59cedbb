"""A copy of a finished run cut back to one of its checkpoints, to resume from there.

A run keeps its last two checkpoints, so the copy of a run of two chunks or more cut back to the
next-to-last holds what an interruption there leaves (that checkpoint, the rows up to it, the
config): resuming it trains only what follows, where interrupting a second run and resuming it
would train the whole run again.
"""

from __future__ import annotations

import pathlib
import shutil

from marlax.experiment.checkpoint import Checkpoints
from marlax.experiment.rundir import EVAL, METRICS, SUMMARY, RunDir


def cut_back(run: RunDir, dest: pathlib.Path, update: int) -> RunDir:
    """A copy of the finished ``run`` at ``dest`` as it stood after the checkpoint of ``update``."""
    shutil.copytree(run.path, dest)
    part = RunDir(dest)
    checkpoints = Checkpoints(part.checkpoints)
    try:
        later = [step for step in checkpoints.manager.all_steps() if step > update]
        assert update in checkpoints.manager.all_steps() and later, (update, checkpoints.manager.all_steps())
    finally:
        checkpoints.close()
    for step in later:
        shutil.rmtree(part.checkpoints / str(step))
    (part.path / SUMMARY).unlink()
    part.write_rows(METRICS, [r for r in run.read_rows(METRICS) if int(r["update"]) <= update])
    evals = [r for r in run.read_rows(EVAL) if r.get("phase") == "train" and int(r["update"]) <= update]
    if evals:
        part.write_rows(EVAL, evals)
    else:  # an interrupted run without periodic evaluations has evaluated nothing yet
        (part.path / EVAL).unlink()
    return part


def resume(config, part: RunDir, update: int, preset: str = "") -> dict:
    """Resume ``part`` (cut back to ``update``) to its end; checks it resumed from ``update``."""
    from marlax.experiment import runner

    messages: list[str] = []
    summary = runner.train(config, part, preset, progress=False, log=messages.append)
    assert any(f"from update {update}/{config.num_updates}" in m for m in messages), messages
    assert summary["finished"]
    return summary
