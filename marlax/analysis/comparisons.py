"""Report sections across runs: metrics against swept values, wall time per step per task and
method, SePS encoder means, and claims (the ``report`` options ``sweeps``, ``step_times``,
``embeddings`` and ``claims``; see :mod:`marlax.studies.report_spec`).

Each function takes the :class:`~marlax.analysis.report.Report` and returns markdown
blocks (figures written into its ``figures/``); a section with no finished run says so.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from marlax.analysis import claims as c
from marlax.analysis import metrics as m
from marlax.analysis import panels
from marlax.analysis.tables import MISSING, number

SEPS_FILE = "seps.json"


def lookup(report: Any) -> c.Lookup:
    """``(task, method) ->`` the finished run, or why there is none."""
    by_pair = {(j["task"], j["method"]): j["label"] for j in report.jobs}

    def find(task: str, method: str) -> m.RunData | str:
        label = by_pair.get((task, method))
        if label is None:
            return c.NOT_RUN
        run = report.runs[label]
        return run if run.finished else "not finished"

    return find


def _spec(report: Any, key: str) -> Any:
    return (report.record.get("report") or {}).get(key)


def _slug(text: str) -> str:
    from marlax.experiment.rundir import slug

    return slug(text)


def _ylabel(metric: str) -> str:
    if metric == c.STEP_TIME:
        return "µs per environment step"
    return f"{m.metric_title(metric)} (sum over agents)"


def sweep_sections(report: Any) -> list[str]:
    """Per ``report.sweeps`` entry: a figure of the metric against x, one line per method (or
    task), and its table of mean ± std."""
    find = lookup(report)
    out = []
    for i, spec in enumerate(_spec(report, "sweeps") or []):
        metric = spec["metric"]
        if spec.get("tasks"):
            names = spec.get("lines") or report.methods
            pairs = {name: [(task, name, x) for task, x in spec["tasks"].items()] for name in names}
        else:
            names = spec.get("lines") or list(report.tasks)
            pairs = {name: [(name, method, x) for method, x in spec["methods"].items()] for name in names}
        lines, rows = [], {}
        for name, points in pairs.items():
            shown = _line_name(report, name, spec)
            xs, means, stds = [], [], []
            for task, method, x in points:
                run = find(task, method)
                found = None if isinstance(run, str) else c.stat(run, metric)
                if found is not None:
                    xs.append(x)
                    means.append(found.mean)
                    stds.append(found.std)
                    rows.setdefault(x, {})[shown] = found.text()
            if xs:
                lines.append(panels.Line(shown, np.array(xs), np.array(means), np.array(stds)))
        out.append(f"### {spec['title']}")
        if not lines:
            out.append("No finished run of this sweep in this budget.")
            continue
        figure = f"sweep-{i + 1}-{_slug(spec['title'])[:40]}.png"
        palette = {**report.palette, **panels_palette(report, lines)}
        panels.sweep(
            report.directory.figures / figure, spec["title"], lines, palette, spec["xlabel"], _ylabel(metric)
        )
        header = [spec["xlabel"], *(ln.name for ln in lines)]
        table = ["| " + " | ".join(header) + " |", "|---:|" + "---:|" * len(lines)]
        for x in sorted(rows):
            cells = [rows[x].get(ln.name, MISSING) for ln in lines]
            table.append(f"| {x:g} | " + " | ".join(cells) + " |")
        out += [f"![{spec['title']}](figures/{figure})", "\n".join(table),
                f"Mean ± std across seeds of {_ylabel(metric)}; error bars: ± 1 std."]  # fmt: skip
    return out


def _line_name(report: Any, name: str, spec: Mapping[str, Any]) -> str:
    return name if spec.get("tasks") else report.tasks.get(name, name)


def panels_palette(report: Any, lines: list[panels.Line]) -> dict[str, str]:
    """Colours for lines that are not methods (tasks), after the methods' own."""
    from marlax.analysis.figures import colours

    extra = [ln.name for ln in lines if ln.name not in report.palette]
    shifted = colours([*report.methods, *extra])
    return {name: shifted[name] for name in extra}


def step_time_sections(report: Any) -> list[str]:
    """Bars of µs per environment step per task and method, and each method's median over tasks."""
    spec = _spec(report, "step_times")
    if not spec:
        return []
    tasks = spec.get("tasks") or list(report.tasks)
    find = lookup(report)
    table: dict[str, list[float]] = {}
    for method in report.methods:
        heights = []
        for task in tasks:
            run = find(task, method)
            heights.append(math.nan if isinstance(run, str) else c.step_time(run))
        if any(math.isfinite(h) for h in heights):
            table[method] = heights
    out = [f"### {spec['title']}"]
    if not table:
        return [*out, "No finished run in this budget."]
    keep = [i for i in range(len(tasks)) if any(math.isfinite(v[i]) for v in table.values())]
    groups = [report.tasks.get(tasks[i], tasks[i]) for i in keep]
    table = {meth: [v[i] for i in keep] for meth, v in table.items()}
    figure = "step-times.png"
    panels.grouped_bars(report.directory.figures / figure, spec["title"], groups, table, report.palette,
                        "µs per environment step (log scale)")  # fmt: skip
    medians = []
    for meth, v in table.items():
        finite = [x for x in v if math.isfinite(x)]
        tasks_word = "task" if len(finite) == 1 else "tasks"
        medians.append(f"{meth} {number(float(np.median(finite)))} µs over {len(finite)} {tasks_word}")
    return [
        *out,
        f"![{spec['title']}](figures/{figure})",
        "Wall time of the training chunks per environment step (all seeds' steps; compilation and "
        "evaluation excluded), one value per run from its summary.json. Median over tasks: "
        + "; ".join(medians)
        + ".",
    ]


def _seps_record(run: m.RunData) -> dict[str, Any] | None:
    path = run.path / SEPS_FILE
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def embedding_sections(report: Any) -> list[str]:
    """One panel per task and SePS run: its chosen seed's encoder means in 2-D (PCA when m > 2)."""
    spec = _spec(report, "embeddings")
    if not spec:
        return []
    wanted = spec.get("methods") or []
    found, notes = [], []
    for task, title in report.tasks.items():
        for job in (j for j in report.jobs if j["task"] == task):
            if wanted and job["method"] not in wanted:
                continue
            record = _seps_record(report.runs[job["label"]])
            if not record or not record.get("seeds"):
                continue
            chosen = record.get("chosen_seed", record["seeds"][0].get("seed"))
            seed = next((s for s in record["seeds"] if s.get("seed") == chosen), record["seeds"][0])
            ari = number(float(seed.get("ari", math.nan)))
            caption = f"{title}, {job['method']}: K = {seed.get('k')}, ARI {ari} (seed {seed.get('seed')})"
            notes.append(f"- {caption}; training's groups {record.get('groups', seed['groups'])}")
            found.append(
                panels.Embedding(
                    caption,
                    np.asarray(seed["encoder_means"], dtype=float),
                    np.asarray(seed["groups"], dtype=int),
                    np.asarray(record.get("agent_types") or [0] * len(seed["groups"]), dtype=int),
                )
            )
    out = [f"### {spec['title']}"]
    if not found:
        return [*out, "No SePS run has written its seps.json in this budget."]
    figure = "embeddings.png"
    panels.embeddings(report.directory.figures / figure, spec["title"], found)
    return [
        *out,
        f"![{spec['title']}](figures/{figure})",
        "Each agent's encoder mean (seps.json, the seed whose assignment training used), in 2-D: as it is "
        "when m <= 2, else its first two principal components (scikit-learn PCA over that run's agents). "
        "ARI: adjusted Rand index of the clusters against the world's agent types.",
        "\n".join(notes),
    ]


def checked_claims(report: Any) -> list[dict[str, Any]]:
    """The study's claims checked against its runs (:func:`marlax.analysis.claims.evaluate`)."""
    spec = _spec(report, "claims")
    if not spec:
        return []
    return c.evaluate(spec, lookup(report), report.tasks, report.methods, report.record.get("budget"))


def claim_sections(report: Any) -> list[str]:
    """Each claim with its verdict, what it rests on and the statement of every check."""
    checked = checked_claims(report)
    return ["\n".join(c.section(checked))] if checked else []
