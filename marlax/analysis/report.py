"""``marlax report DIR``: a study's report (``report.md``, figures in ``figures/``), recomputed
from the run directories' CSV files.

Every number comes from the runs' ``eval.csv``, ``metrics.csv`` and
``summary.json`` at the time the report is written, never from a copy; the study
record (``study.json``) only says which runs belong to which task and method,
and ``status.json`` why a run failed. Only finished runs enter tables and
figures; the others are listed with their state. A folder of plain run
directories without a ``study.json`` is reported too: each run is a method, its
preset (or environment) its task.

Sections: results tables (see :mod:`marlax.analysis.tables`; an extra group
aggregates tasks by normalised scores, 0 = the uniform random policy and 1 = the
task's best mean), learning curves per task, optionally a training metric per
block of updates (``report.blocks``: a table and an error-bar figure per task,
e.g. a per-100-episode reward), the optional sections of
:mod:`marlax.analysis.comparisons` (metrics against swept values, SePS encoder
means, a wall-time figure, claims checked against the runs), ``metrics.csv`` columns against env
steps (``report.training``, :mod:`marlax.analysis.training`), episodes of trained runs as GIFs and
trajectory figures (``report.episodes``, :mod:`marlax.analysis.episodes`), wall time per step, the
runs with links to their directories and states, and the machine, budget and commit.
"""

from __future__ import annotations

import json
import math
import pathlib
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from marlax.analysis import comparisons, episodes, figures, tables, training
from marlax.analysis import metrics as m
from marlax.errors import MarlaxError
from marlax.experiment.rundir import RunDir, atomic_write

AGGREGATE = "all tasks (normalised)"
WALL_TIME = "## Wall time per step"
MACHINE = "## Machine and code"


def _synthesise(path: pathlib.Path) -> dict[str, Any]:
    """A study record for a folder of plain run directories (in ``path/runs`` or ``path``)."""
    folder = path / "runs" if (path / "runs").is_dir() else path
    jobs = []
    for child in sorted(p for p in folder.iterdir() if p.is_dir()) if folder.is_dir() else []:
        run = RunDir(child)
        if run.is_run():
            config = run.config()
            task = str(config.get("preset") or config.get("env", {}).get("id", "runs"))
            where = str(child.relative_to(path))
            jobs.append({"label": child.name, "task": task, "method": child.name, "dir": where})
    if not jobs:
        raise MarlaxError(f"{str(path)!r} holds no study (no study.json) and no run directories")
    tasks = list(dict.fromkeys(j["task"] for j in jobs))
    return {
        "name": path.name,
        "description": f"the runs found in {path}",
        "tasks": {t: t for t in tasks},
        "methods": [j["method"] for j in jobs],
        "jobs": jobs,
    }


def _run_dir(job: Mapping[str, Any]) -> str:
    return str(job.get("dir") or f"runs/{job['label']}")


def _expand(metrics: Sequence[str], runs: Sequence[m.RunData]) -> list[str]:
    keys: list[str] = []
    for run in runs:
        keys.extend(k for k in m.world_keys(run) if k not in keys)
    out: list[str] = []
    for name in metrics:
        out.extend([f"world:{k}" for k in keys] if name == m.WORLD else [name])
    return list(dict.fromkeys(out))


class Report:
    """The data behind one report: the record, the parsed runs and their states."""

    def __init__(self, path: pathlib.Path):
        from marlax.experiment.studydir import StudyDir

        self.path = path
        self.directory = StudyDir(path)
        self.record = self.directory.study() or _synthesise(path)
        self.status = self.directory.status()
        self.jobs: list[dict[str, Any]] = list(self.record["jobs"])
        self.runs = {j["label"]: m.load(path / _run_dir(j)) for j in self.jobs}
        self.tasks: dict[str, str] = dict(self.record["tasks"])
        methods = self.record.get("methods") or dict.fromkeys(j["method"] for j in self.jobs)
        self.methods: list[str] = list(methods)
        self.palette = figures.colours(self.methods)

    def finished(self, task: str) -> list[tuple[str, m.RunData]]:
        """``[(method, run)]`` of the task's finished runs, in method order."""
        found = {j["method"]: self.runs[j["label"]] for j in self.jobs if j["task"] == task}
        return [(meth, found[meth]) for meth in self.methods if meth in found and found[meth].finished]

    def all_finished(self) -> list[m.RunData]:
        return [r for r in self.runs.values() if r.finished]

    # -- tables ---------------------------------------------------------------------------------

    def chosen_tasks(self, only: Sequence[str] = ()) -> list[str]:
        """The study's tasks in order, those in ``only`` alone when it is not empty."""
        return [t for t in self.tasks if not only or t in only]

    def rows(self, metrics: Sequence[str], only: Sequence[str] = ()) -> list[tables.Row]:
        """One row per finished run of the tasks in ``only`` (empty: every task), then the
        normalised aggregate over those tasks."""
        chosen = self.chosen_tasks(only)
        out = []
        for task in chosen:
            title = self.tasks[task]
            for method, run in self.finished(task):
                strata = {}
                for metric in metrics:
                    values = m.per_seed(run, metric)
                    if values:
                        strata[metric] = [[values[s] for s in sorted(values)]]
                out.append(tables.Row(title, method, strata))
        out.extend(self.aggregate_rows([x for x in metrics if not x.startswith("world:")], chosen))
        return out

    def aggregate_rows(self, metrics: Sequence[str], chosen: Sequence[str]) -> list[tables.Row]:
        """Per method, each of the ``chosen`` tasks' scores normalised (0: random policy, 1: the
        task's best mean)."""
        if len(chosen) < 2 or not metrics:
            return []
        scores: dict[str, dict[str, list[list[float]]]] = {}
        for metric in metrics:
            for task in chosen:
                found = self.finished(task)
                per_method = {meth: list(m.per_seed(run, metric).values()) for meth, run in found}
                means = [float(np.mean(v)) for v in per_method.values() if v]
                randoms = [v for _, run in found if math.isfinite(v := m.random_value(run, metric))]
                if not means or not randoms:
                    continue
                low, high = float(np.mean(randoms)), max(means)
                if not math.isfinite(high - low) or abs(high - low) < 1e-12:
                    continue
                for meth, values in per_method.items():
                    if values:
                        normalised = [(v - low) / (high - low) for v in values]
                        scores.setdefault(meth, {}).setdefault(metric, []).append(normalised)
        full = len(chosen)
        return [
            tables.Row(AGGREGATE, meth, {k: v for k, v in scores[meth].items() if len(v) == full})
            for meth in self.methods
            if meth in scores and any(len(v) == full for v in scores[meth].values())
        ]

    def table_sections(self) -> list[str]:
        out = []
        finished = self.all_finished()
        specs = self.record.get("report", {}).get("tables") or [
            {"title": "Evaluation return", "metrics": ["final_return", "max_return", "auc"]},
            {"title": "World metrics (final evaluation)", "metrics": ["world"]},
        ]
        for spec in specs:
            wanted = _expand(spec["metrics"], finished)
            have = [x for x in wanted if any(m.per_seed(r, x) for r in finished)]
            lacking = [x for x in wanted if x not in have]
            if not have and set(spec["metrics"]) == {m.WORLD}:
                continue  # the runs' worlds report no metrics of their own
            out.append(f"### {spec['title']}")
            if not have:
                out.append("No finished run has these metrics yet.")
                continue
            kinds = m.world_kinds(finished)
            titles = {x: m.metric_title(x, kinds) for x in have}
            ranked = {x for x in have if not x.startswith("world:") and x not in m.BASELINES}
            only = spec.get("tasks") or ()
            out.append(tables.markdown(self.rows(have, only), have, titles, ranked=ranked))
            legend = tables.LEGEND
            if any(x.startswith("world:") for x in have):
                legend += (
                    " World metrics are not ranked: whether more is better depends on the metric. Each"
                    " says its kind: a rate per episode (the fraction of episodes in which the event"
                    " happened), a total per episode, or a per-step mean."
                )
            if any(x in m.BASELINES for x in have):
                legend += " The uniform random policy is a baseline, not a method: its column is not ranked."
            if len(self.chosen_tasks(only)) > 1:
                legend += (
                    f" *{AGGREGATE}*: each task's scores mapped to 0 = uniform random policy, 1 = the task's"
                    " best mean, bootstrap stratified by task."
                )
            out.append(legend)
            for x in lacking:
                why = "no periodic evaluations in these runs" if x == "auc" else "not in these runs"
                out.append(f"- {m.metric_title(x, kinds)}: {why}.")
        return out

    # -- figures --------------------------------------------------------------------------------

    def figure_sections(self) -> list[str]:
        from marlax.experiment.rundir import slug

        out = []
        want_eval = self.record.get("report", {}).get("curves", "eval") == "eval"
        for task, title in self.tasks.items():
            found = self.finished(task)
            if not found:
                continue
            evals = {meth: m.eval_curve(run) for meth, run in found}
            use_eval = want_eval and all(steps.size for steps, _ in evals.values())
            curves = []
            for meth, run in found:
                steps, values = evals[meth] if use_eval else m.train_curve(run)
                curves.append(figures.Curve(meth, steps, values))
            randoms = [v for _, run in found if math.isfinite(v := m.random_value(run, "final_return"))]
            mode = m.trained_mode(found[0][1]) or "sample"
            actions = "greedy" if mode == "greedy" else "sampled-action"
            what = f"{actions} evaluation return" if use_eval else "training episode return"
            name = f"curves-{slug(task)}.png"
            self.curve_figure(name, f"{title}: {what}", curves, f"{what} (sum over agents)", randoms)
            caption = (
                f"{what.capitalize()} against environment steps per seed, mean across seeds with ± 1 std "
                "shaded; dashed: the uniform random policy."
            )
            if want_eval and not use_eval:
                caption += " (These runs have no periodic evaluations, so the training return is shown.)"
            out += [f"### {title}", f"![{title}: {what}](figures/{name})", caption]
            out += self.world_curves(task, title, found)
        return out

    def curve_figure(self, name: str, title: str, curves: list, ylabel: str, randoms: list[float]) -> None:
        """``figures/NAME``: curves against env steps, the random policy's mean dashed when known."""
        figures.learning_curves(
            self.directory.figures / name,
            title,
            curves,
            self.palette,
            ylabel=ylabel,
            reference=float(np.mean(randoms)) if randoms else None,
            reference_label="uniform random policy (final evaluation)",
        )

    def world_curves(self, task: str, title: str, found: list[tuple[str, Any]]) -> list[str]:
        """``report.eval_curves``: each world metric of the task's evaluations against env steps."""
        from marlax.experiment.rundir import slug

        wanted = self.record.get("report", {}).get("eval_curves", [])
        if not wanted:
            return []  # world_kinds imports the runs' world modules: not for reports without these
        out: list[str] = []
        kinds = m.world_kinds([run for _, run in found])
        for metric in wanted:
            key = metric[6:]
            evals = [(meth, *m.eval_curve(run, key)) for meth, run in found]
            if not all(steps.size and np.isfinite(values).any() for _, steps, values in evals):
                continue
            curves = [figures.Curve(meth, steps, values) for meth, steps, values in evals]
            randoms = [v for _, run in found if math.isfinite(v := m.random_value(run, metric))]
            what = m.metric_title(metric, kinds).removeprefix("final ")
            name = f"curves-{slug(task)}-{slug(key)}.png"
            self.curve_figure(name, f"{title}: {what}", curves, what, randoms)
            caption = f"Evaluation {what} against env steps per seed, mean across seeds, ± 1 std shaded"
            caption += "; dashed: the uniform random policy." if randoms else "."
            out += [f"![{title}: {what}](figures/{name})", caption]
        return out

    def block_sections(self) -> list[str]:
        """The ``report.blocks`` metric per block of updates: a table and an error-bar figure per
        task, and the methods ordered by their last block's mean."""
        from marlax.experiment.rundir import slug

        spec = self.record.get("report", {}).get("blocks")
        if not spec:
            return []
        size, metric, unit = int(spec["updates"]), str(spec["metric"]), str(spec.get("unit") or "updates")
        out = []
        for task, title in self.tasks.items():
            stats = [(meth, m.block_stats(run, metric, size)) for meth, run in self.finished(task)]
            stats = [(meth, b) for meth, b in stats if b.mean.size]
            if not stats:
                continue
            lines = _block_table(stats, unit)
            name = f"blocks-{slug(task)}.png"
            figures.block_errorbars(
                self.directory.figures / name,
                f"{title}: training {metric.replace('_', ' ')} per {size} {unit}",
                [figures.BlockSeries(meth, b.last, b.mean, b.std) for meth, b in stats],
                self.palette,
                xlabel=f"{unit} (end of each block of {size})",
                ylabel=f"{metric.replace('_', ' ')} (mean ± 1 std per block)",
            )
            ranked = sorted(stats, key=lambda item: -item[1].mean[-1])
            order = " > ".join(f"{meth} ({tables.number(b.mean[-1])})" for meth, b in ranked)
            out += [
                f"### {title}",
                "\n".join(lines),
                f"![{title}: {metric} per {size} {unit}](figures/{name})",
                f"Mean ± std of the training {metric.replace('_', ' ')} over each block of {size} {unit}, "
                f"all seeds' rows pooled (metrics.csv). Order by the last block's mean: {order}.",
            ]
        return out

    # -- other sections -------------------------------------------------------------------------

    def wall_time(self) -> list[str]:
        header = (
            "| task | method | seeds | env steps per seed | compile s | train s | env steps/s "
            "| µs per env step |"
        )
        lines = [header, "|---|---|---:|---:|---:|---:|---:|---:|"]
        for task, title in self.tasks.items():
            for method, run in self.finished(task):
                s = run.summary
                rate = float(s.get("env_steps_per_second") or math.nan)
                cells = [
                    title,
                    method,
                    str(s.get("seeds", "")),
                    f"{int(s.get('env_steps_per_seed', 0)):,}",
                    tables.number(float(s.get("compile_seconds", math.nan))),
                    tables.number(float(s.get("train_seconds", math.nan))),
                    f"{rate:,.0f}" if math.isfinite(rate) else tables.MISSING,
                    tables.number(1e6 / rate) if rate and math.isfinite(rate) else tables.MISSING,
                ]
                lines.append("| " + " | ".join(cells) + " |")
        note = (
            "From each run's summary.json: env steps/s counts all seeds together over the training chunks "
            "(compilation and evaluation excluded); a resumed run reports its last session's times."
        )
        return [WALL_TIME, "", *lines, "", note]

    def state(self, job: Mapping[str, Any]) -> str:
        label = job["label"]
        run = self.runs[label]
        if run.finished:
            return "finished"
        entry = self.status.get(label, {})
        if entry.get("state") == "failed":
            return f"failed: {entry.get('reason', 'unknown reason')}"
        return "not finished" if run.config else "not started"

    def run_list(self) -> list[str]:
        lines = ["| run | task | method | state |", "|---|---|---|---|"]
        for job in self.jobs:
            where = _run_dir(job)
            link = f"[{where}]({where}/)" if (self.path / where).exists() else where
            task = self.tasks.get(job["task"], job["task"])
            lines.append(f"| {link} | {task} | {job['method']} | {self.state(job)} |")
        failed = [(j["label"], s) for j in self.jobs if (s := self.state(j)).startswith("failed")]
        out = ["## Runs", "", *lines]
        if failed:
            out += ["", "Failed runs:", *[f"- {label}: {s[len('failed: ') :]}" for label, s in failed]]
        return out

    def header(self) -> list[str]:
        record = self.record
        out = [f"# Study: {record.get('name', self.path.name)}", "", str(record.get("description", ""))]
        budget = record.get("budget")
        if budget == "quick":
            minutes = record.get("quick_minutes")
            unit = "minute" if minutes == 1 else "minutes"
            within = f", meant to finish within {minutes:g} {unit} on a 2-core CPU" if minutes else ""
            out += ["", f"Budget: **quick** (reduced{within}). Against the full (paper's) budget it changes:"]
            out += [f"- {line}" for line in record.get("budget_changes") or ["nothing"]]
        elif budget == "full":
            out += ["", "Budget: **full** (the paper's)."]
        elif budget and record.get("budget_changes"):
            about = record.get("budget_description")
            out += [
                "",
                f"Budget: **{budget}**{f' ({about})' if about else ''}. Against the full (paper's) "
                "budget it changes:",
            ]
            out += [f"- {line}" for line in record["budget_changes"]]
        elif budget:
            out += ["", "Budget: the runs' own settings (the study has no quick and full budgets)."]
        seeds = sorted({int(j["seeds"]) for j in self.jobs if "seeds" in j})
        evaluation = record.get("evaluation") or {}
        facts = []
        if seeds:
            facts.append(f"seeds per run: {'/'.join(map(str, seeds))}")
        if evaluation.get("episodes"):
            facts.append(f"evaluation: {evaluation['episodes']} episodes per seed")
        if evaluation.get("greedy") is not None:
            facts.append("greedy actions" if evaluation["greedy"] else "sampled actions")
        if evaluation.get("periodic"):
            facts.append(f"{evaluation['periodic']} periodic evaluations during training")
        done = sum(r.finished for r in self.runs.values())
        facts.append(f"{done} of {len(self.jobs)} runs finished")
        out += ["", "; ".join(facts).capitalize() + "."]
        return out

    def machine(self) -> list[str]:
        from marlax.analysis import machine

        info = self.record.get("machine") or machine.describe()
        commit = self.record.get("commit") or machine.commit()
        cores = f"{info.get('cores', '?')} cores ({info.get('usable_cores', '?')} usable)"
        host = ", ".join(str(x) for x in (info.get("cpu", "unknown CPU"), cores, info.get("platform")) if x)
        versions = ", ".join(
            f"{name} {info[key]}" for key, name in (("jax", "jax"), ("jaxlib", "jaxlib"), ("numpy", "numpy"),
                                                    ("python", "Python")) if info.get(key)
        )  # fmt: skip
        lines = [
            MACHINE,
            "",
            f"- machine: {host}",
            f"- versions: {versions or 'unknown'}",
            f"- commit: {commit}",
        ]
        if self.record.get("executor"):
            lines.append(f"- executor: {self.record['executor']}")
        if self.record.get("created"):
            lines.append(f"- study started: {self.record['created']}")
        return lines

    def markdown(self) -> str:
        parts = [*self.header(), "", "## Results", "", *_blank_separated(self.table_sections())]
        figures_part = self.figure_sections()
        if figures_part:
            parts += ["", "## Learning curves", "", *_blank_separated(figures_part)]
        blocks_part = self.block_sections()
        if blocks_part:
            spec = self.record["report"]["blocks"]
            what = f"{spec['metric'].replace('_', ' ')} per {spec['updates']} {spec.get('unit') or 'updates'}"
            parts += ["", f"## Training {what}", "", *_blank_separated(blocks_part)]
        for heading, make in (
            ("Metrics against swept values", comparisons.sweep_sections),
            ("SePS encoder means", comparisons.embedding_sections),
            ("Wall time per environment step", comparisons.step_time_sections),
            ("Claims", comparisons.claim_sections),
            ("Training metrics", training.sections),
            ("Episodes", episodes.sections),
        ):
            part = make(self)
            if part:
                parts += ["", f"## {heading}", "", *_blank_separated(part)]
        parts += ["", *self.run_list(), "", *self.wall_time(), "", *self.machine()]
        return "\n".join(parts).rstrip() + "\n"


def _block_table(stats: Sequence[tuple[str, m.Blocks]], unit: str) -> list[str]:
    """Markdown rows: one per block (its span of updates), one ``mean ± std`` column per method."""
    spans = sorted({(int(f), int(last)) for _, b in stats for f, last in zip(b.first, b.last, strict=True)})
    lines = [f"| {unit} | " + " | ".join(meth for meth, _ in stats) + " |", "|---|" + "---:|" * len(stats)]
    for first, last in spans:
        cells = []
        for _, b in stats:
            at = np.flatnonzero(b.first == first)
            if at.size:
                cells.append(f"{tables.number(b.mean[at[0]])} ± {tables.number(b.std[at[0]])}")
            else:
                cells.append(tables.MISSING)
        lines.append(f"| {first}-{last} | " + " | ".join(cells) + " |")
    return lines


def _blank_separated(blocks: Sequence[str]) -> list[str]:
    out: list[str] = []
    for block in blocks:
        out += [block, ""]
    return out[:-1] if out else out


CLAIMS = "claims.json"
"""Beside ``report.md``: the study's name, budget and its claims as checked (``claims.evaluate``)."""


def write(path: str | pathlib.Path) -> pathlib.Path:
    """Write ``report.md``, its figures and, for a study with claims, ``claims.json`` for the
    study (or folder of runs) at ``path``."""
    folder = pathlib.Path(path)
    if not folder.is_dir():
        raise MarlaxError(f"{str(folder)!r} is not a directory")
    report = Report(folder)
    text = report.markdown()
    target = folder / "report.md"
    atomic_write(target, text)
    checked = comparisons.checked_claims(report)
    if checked:  # the claims page of the committed reports (docs/results/) reads these
        record = {
            "study": report.record.get("name"),
            "budget": report.record.get("budget"),
            "claims": checked,
        }
        atomic_write(folder / CLAIMS, json.dumps(record, indent=1) + "\n")
    _remove_unlinked_figures(report.directory.figures, text, episodes.records(report))
    return target


def _remove_unlinked_figures(folder: pathlib.Path, text: str, keep: set[str]) -> None:
    """Delete the files in ``folder`` that ``text`` does not link (``figures/NAME``) and ``keep`` does
    not name: an earlier report's figures whose names changed (another seed, mode or task) would
    otherwise stay beside the current ones."""
    if not folder.is_dir():
        return
    for path in folder.iterdir():
        if path.is_file() and path.name not in keep and f"]({folder.name}/{path.name})" not in text:
            path.unlink()
