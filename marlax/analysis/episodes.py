"""The report option ``episodes``: one episode of a trained run, as an animated GIF and, for worlds
that draw whole episodes, a trajectory figure beside it.

Each entry (``{task, method, title, greedy, seed}``, :class:`marlax.studies.report_spec.Episode`)
loads the run's latest checkpoint with :func:`marlax.policy.load`, plays one episode of its
trained seed index ``seed`` (``best``: the seed with the highest final evaluation return;
greedy or sampled actions; default: the mode the run evaluated with) from the fixed key
:data:`marlax.analysis.render.EPISODE_KEY`, and writes ``figures/episode-LABEL.gif`` with
:func:`marlax.analysis.render.write_gif`. A world whose unwrapped environment has
``render_trajectory(states, ax, by_agent=False)`` (area coverage) also gets
``figures/trajectory-LABEL.png``: the episode's paths and covered tiles, and beside them the
tiles tinted by the agent first on each (the paper's division of labour). Runs that
are not finished are listed, not rendered.

Each rendered entry also writes its markdown to ``figures/episode-LABEL.json``. A run without
checkpoints (a report folder kept without them, as ``docs/results/`` keeps studies) is not played
again: its entry is that stored markdown, beside the figures already in the folder, so the page
regenerates the same from the files it keeps; with neither, the entry says so.
"""

from __future__ import annotations

import inspect
import json
import textwrap
from typing import Any

from marlax.analysis import figures
from marlax.analysis import metrics as m
from marlax.errors import MarlaxError
from marlax.files import atomic_write


def _file_stem(spec: dict[str, Any]) -> str:
    from marlax.experiment.rundir import slug

    mode = {True: "greedy", False: "sample", None: "run-mode"}[spec.get("greedy")]
    return slug(f"{spec['task']}-{spec['method']}-seed{spec.get('seed', 0)}-{mode}")


def _seed_index(spec: dict[str, Any], run: m.RunData, seeds: int) -> tuple[int, str]:
    """The trained seed index an entry plays and how it was chosen (``best``: the highest final
    evaluation return of the run's own mode, the first such seed on a tie)."""
    seed = spec.get("seed", 0)
    if seed != "best":
        return int(seed), ""
    finals = m.per_seed(run, "final_return")
    if not finals:
        raise MarlaxError("seed best needs the run's final evaluation, which eval.csv lacks")
    best = max(range(seeds), key=lambda i: finals.get(i, -float("inf")))  # max keeps the first on a tie
    return best, f", the best final evaluation return of {seeds} seeds"


def trajectory_figure(env: Any, states: list[Any], path: Any, title: str) -> bool:
    """Write the world's trajectory drawing of ``states`` to ``path`` (PNG): the paths, and a
    second panel by agent when ``render_trajectory`` takes ``by_agent``. False when the world
    draws no trajectories."""
    draw = getattr(env.unwrapped, "render_trajectory", None)
    if draw is None:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    two = "by_agent" in inspect.signature(draw).parameters
    fig, axes = plt.subplots(1, 2 if two else 1, figsize=(10 if two else 5, 6.0), dpi=110, squeeze=False)
    draw(states, axes[0, 0])
    if two:
        draw(states, axes[0, 1], by_agent=True)
    fig.suptitle(textwrap.fill(title, 110 if two else 55), fontsize=10)  # wrapped to the canvas width
    figures.save_figure(fig, path)
    return True


def _render(report: Any, spec: dict[str, Any], run: m.RunData, title: str) -> list[str]:
    import jax

    from marlax import policy
    from marlax.analysis import render

    loaded = policy.load(run.path)
    seeds = jax.tree_util.tree_leaves(loaded.params)[0].shape[0]
    seed, chosen = _seed_index(spec, run, seeds)
    if seed >= seeds:
        return [f"- {title}: not rendered: seed index {seed} is out of range; the run has {seeds} seeds."]
    greedy = spec.get("greedy")
    if greedy is None:
        greedy = m.trained_mode(run) == "greedy"
    states, total = render.episode_states(
        loaded.env, loaded.policy, loaded.seed(seed), jax.random.PRNGKey(render.EPISODE_KEY), bool(greedy)
    )
    stem = _file_stem(spec)
    folder = report.directory.figures
    render.write_gif(loaded.env, states, total, folder / f"episode-{stem}.gif")
    images = [f"![{title}: episode](figures/episode-{stem}.gif)"]
    actions = "greedy" if greedy else "sampled"
    facts = (
        f"{len(states) - 1} steps, return {total:.2f} (sum over agents), {actions} actions, seed index "
        f"{seed}{chosen}, checkpoint of update {loaded.update}"
    )
    if trajectory_figure(loaded.env, states, folder / f"trajectory-{stem}.png", f"{title} ({facts})"):
        images.append(f"![{title}: trajectories](figures/trajectory-{stem}.png)")
        facts += (
            "; right of the animation: each agent's path (circle: start, cross: last cell) over the tiles "
            "covered during the episode, and the tiles tinted by the agent first on each"
        )
    return [f"### {title}", " ".join(images), f"One episode: {facts}."]


def _stored(report: Any, spec: dict[str, Any], run: m.RunData, title: str) -> list[str] | None:
    """The markdown an earlier report wrote for this entry when ``run`` keeps no checkpoints to play
    it again (None: it has them); a one-line note when nothing was stored either."""
    from marlax.experiment.rundir import RunDir

    kept = RunDir(run.path).checkpoints
    if kept.is_dir() and any(kept.iterdir()):
        return None
    stored = report.directory.figures / _record_name(spec)
    if stored.is_file():
        return list(json.loads(stored.read_text())["lines"])
    return [f"- {title}: not rendered: the run keeps no checkpoints, and no earlier report stored it."]


def _specs(report: Any) -> list[dict[str, Any]]:
    """The study's ``report.episodes`` entries."""
    return (report.record.get("report") or {}).get("episodes") or []


def records(report: Any) -> set[str]:
    """The names in ``figures/`` of the stored markdown of every ``report.episodes`` entry."""
    return {_record_name(spec) for spec in _specs(report)}


def _record_name(spec: dict[str, Any]) -> str:
    return f"episode-{_file_stem(spec)}.json"


def sections(report: Any) -> list[str]:
    """Markdown blocks of every ``report.episodes`` entry (figures into the report's ``figures/``)."""
    specs = _specs(report)
    by_pair = {(j["task"], j["method"]): j["label"] for j in report.jobs}
    out = []
    for spec in specs:
        task, method = spec["task"], spec["method"]
        title = spec.get("title") or f"{method} on {report.tasks.get(task, task)}"
        label = by_pair.get((task, method))
        if label is None:
            out.append(f"- {title}: not rendered: {method} on {task} is not run in this budget.")
            continue
        run = report.runs[label]
        if not run.finished:
            state = next(j for j in report.jobs if j["label"] == label)
            out.append(f"- {title}: not rendered: the run is {report.state(state)}.")
            continue
        kept = _stored(report, spec, run, title)
        if kept is not None:
            out += kept
            continue
        try:
            lines = _render(report, spec, run, title)
            record = report.directory.figures / _record_name(spec)
            atomic_write(record, json.dumps({"lines": lines}, indent=1) + "\n")
            out += lines
        except (MarlaxError, OSError) as err:  # the report goes on without this episode
            out.append(f"- {title}: not rendered: {err}")
    return out
