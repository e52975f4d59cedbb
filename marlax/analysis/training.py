"""The report option ``training``: columns of the runs' ``metrics.csv`` against environment steps.

Each entry (``{title, metrics, tasks}``, :class:`marlax.studies.report_spec.Training`) draws one
figure per task: a curve per method and listed column the method's run logged (the mean across
seeds with ± 1 std shaded, as the learning curves are drawn), the method's colour the study's,
the line style the column's. A column a run did not log is skipped (its name is listed under the
figure); a task where no run logged any of the columns gets no figure. E.g. the two teams'
training returns (``predators_episode_return``, ``prey_episode_return``) and actor losses
(``actor_loss``, ``policy_loss``, ``predators_actor_loss``) of the UAV tracking paper.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from marlax.analysis import figures
from marlax.analysis import metrics as m

LINESTYLES = ("-", "--", ":", "-.")


def column_curve(run: m.RunData, column: str) -> tuple[np.ndarray, np.ndarray] | None:
    """``(env_steps [U], values [S, U])`` of ``column`` in the run's ``metrics.csv``, or None when
    the run did not log it (absent, or NaN in every row)."""
    from marlax.experiment.plots import seed_curves

    rows = [r for r in run.metrics if column in r]
    if not rows or not any(math.isfinite(r[column]) for r in rows):
        return None
    return seed_curves(rows, column)


def _ylabel(columns: list[str]) -> str:
    if len(columns) == 1:
        return columns[0].replace("_", " ")
    return "value (metrics.csv column: see the legend)"


def sections(report: Any) -> list[str]:
    """Markdown blocks of every ``report.training`` entry, figures written to the report's
    ``figures/`` (``training-ENTRY-TASK.png``)."""
    from marlax.experiment.rundir import slug

    out = []
    specs = (report.record.get("report") or {}).get("training") or []
    for index, spec in enumerate(specs):
        columns = [str(c) for c in spec["metrics"]]
        styles = {c: LINESTYLES[i % len(LINESTYLES)] for i, c in enumerate(columns)}
        for task in spec.get("tasks") or list(report.tasks):
            title = report.tasks.get(task, task)
            curves, missing = [], []
            for method, run in report.finished(task):
                for column in columns:
                    found = column_curve(run, column)
                    if found is None:
                        missing.append(f"{column} ({method})")
                        continue
                    steps, values = found
                    label = f"{method}: {column}"
                    curves.append(figures.Curve(method, steps, values, label, styles[column]))
            if not curves:
                continue
            name = f"training-{index}-{slug(task)}.png"
            shown = list(dict.fromkeys(c.label.split(": ", 1)[1] for c in curves))
            figures.learning_curves(
                report.directory.figures / name,
                f"{title}: {spec['title']}",
                curves,
                report.palette,
                ylabel=_ylabel(shown),
            )
            caption = (
                "Training metrics (each run's metrics.csv, one row per seed and update) against environment "
                "steps per seed, mean across seeds with ± 1 std shaded; colour: method, line style: column."
            )
            if missing:
                caption += " Not logged by the run, so not drawn: " + ", ".join(missing) + "."
            out += [f"### {spec['title']}: {title}", f"![{title}: {spec['title']}](figures/{name})", caption]
    return out
