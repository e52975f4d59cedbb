"""Study specifications: what a study runs, with which budgets, and what it reports.

A study is data, a YAML file whose first line is a ``# description`` comment::

    seeds: 3
    quick_minutes: 20            # the quick budget fits a 2-core CPU in this many minutes
    tasks:
      spread: {title: "simple_spread, 3 agents"}
    runs:                        # each entry is one run, or one run per grid point
      - task: spread
        method: IPPO
        preset: ippo_spread
        overrides: [algo.lr=3e-4]  # nested lists (anchors of shared settings) are flattened
        grid: {sharing.scheme: [none, full]}
        names: {sharing.scheme: {none: NoPS, full: FuPS}}
    evaluation: {episodes: 100, greedy: true, periodic: 40}
    budgets:
      quick: {seeds: 3, overrides: [...], tasks: {spread: [train.total_steps=1000000]}}
      full: {seeds: 10, tasks: {spread: [train.total_steps=20000000]}}
      # a budget may train only some runs: only: [TASK or RUN LABEL, ...]
      # further named budgets (marlax reproduce NAME --budget B) may follow, each with an
      # optional description: what it is for
    report:
      tables: [{title: Evaluation return, metrics: [final_return, max_return, auc]}]
      curves: eval
      eval_curves: [world:win_rate]   # optional: world metrics of the evaluations over training
      blocks: {updates: 100, metric: episode_return, unit: updates}   # optional
      # optional: sweeps, step_times, embeddings, claims, training, episodes
      # (see marlax.studies.report_spec)
    reference: {machine: ..., compile_seconds: 12, steps_per_second: {LABEL: 60000}}
    x-shared: [&lr [algo.lr=3e-4]]   # keys starting with x- only hold YAML anchors

A grid entry expands to one run per combination; its method name is the entry's
``method`` followed by the display ``names`` of its values (or ``key=value``), its
label (the run's folder under ``runs/``) the slug of ``task-method``. Unknown keys
are one-line errors. :func:`load` reads a bundled study (``marlax/studies/NAME.yaml``)
or a YAML file given by path.
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import pathlib
from collections.abc import Mapping
from typing import Any

import yaml

from marlax.errors import MarlaxError, suggest
from marlax.fields import parse_yaml
from marlax.studies import grid as grids
from marlax.studies import report_spec

CURVES = ("eval", "train")


@dataclasses.dataclass(frozen=True)
class Evaluation:
    """The evaluation protocol: episodes per seed, greedy or sampled actions, and how many
    periodic evaluations spread over training (0: only the final one). None keeps the preset's."""

    episodes: int | None = None
    greedy: bool | None = None
    periodic: int | None = None

    def merged(self, other: Evaluation | None) -> Evaluation:
        """This protocol with ``other``'s fields that are set."""
        if other is None:
            return self
        pairs = zip(dataclasses.astuple(self), dataclasses.astuple(other), strict=True)
        return Evaluation(*(b if b is not None else a for a, b in pairs))


@dataclasses.dataclass(frozen=True)
class Budget:
    """A training budget: seeds, overrides for every run and for each task's runs, evaluation,
    and ``only``: the tasks and run labels it trains (empty: every run)."""

    name: str
    seeds: int | None = None
    overrides: tuple[str, ...] = ()
    tasks: Mapping[str, tuple[str, ...]] = dataclasses.field(default_factory=dict)
    evaluation: Evaluation | None = None
    only: tuple[str, ...] = ()
    description: str = ""

    def includes(self, run: Run) -> bool:
        """Whether this budget trains ``run`` (its task or its label is in ``only``)."""
        return not self.only or run.task in self.only or run.label in self.only


@dataclasses.dataclass(frozen=True)
class Task:
    """A task (an environment setting) the study compares methods on."""

    name: str
    title: str


@dataclasses.dataclass(frozen=True)
class Run:
    """One run of a study: a label (its folder), its task and method, a preset and overrides."""

    label: str
    task: str
    method: str
    preset: str
    overrides: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True)
class Table:
    """A report table: one row per task and method, a column pair per metric; ``tasks``: only
    these tasks' rows (empty: every task)."""

    title: str
    metrics: tuple[str, ...]
    tasks: tuple[str, ...] = ()

    def record(self) -> dict[str, Any]:
        """The JSON form in ``study.json``."""
        return {"title": self.title, "metrics": list(self.metrics), "tasks": list(self.tasks)}


@dataclasses.dataclass(frozen=True)
class Blocks:
    """A training metric (a ``metrics.csv`` column) per block of ``updates`` consecutive updates:
    its mean and std over each block, all seeds pooled, as a table and an error-bar figure per task
    (e.g. the sim-to-real paper's per-100-episode Figure 3). ``unit`` names an update in the
    report (``episodes`` for learners whose update is one episode)."""

    updates: int
    metric: str = "episode_return"
    unit: str = "updates"


@dataclasses.dataclass(frozen=True)
class Report:
    """What the report holds: tables, learning curves of ``curves`` (eval or train return),
    optionally a training metric per block of updates (``blocks``), metrics against swept values
    (``sweeps``), a wall-time figure (``step_times``), SePS encoder means (``embeddings``),
    claims checked against the runs (``claims``), training metrics against env steps
    (``training``) and episodes of trained runs (``episodes``; see
    :mod:`marlax.studies.report_spec`)."""

    tables: tuple[Table, ...] = (
        Table("Evaluation return", ("final_return", "max_return", "auc")),
        Table("World metrics (final evaluation)", ("world",)),
    )
    curves: str = "eval"
    blocks: Blocks | None = None
    sweeps: tuple[report_spec.Sweep, ...] = ()
    step_times: report_spec.StepTimes | None = None
    embeddings: report_spec.Embeddings | None = None
    claims: tuple[report_spec.Claim, ...] = ()
    training: tuple[report_spec.Training, ...] = ()
    episodes: tuple[report_spec.Episode, ...] = ()
    eval_curves: tuple[str, ...] = ()

    def record(self) -> dict[str, Any]:
        """The JSON form a study directory's ``study.json`` keeps."""
        return {
            "tables": [t.record() for t in self.tables],
            "curves": self.curves,
            "blocks": dataclasses.asdict(self.blocks) if self.blocks else None,
            "sweeps": report_spec.record(self.sweeps),
            "step_times": report_spec.record(self.step_times),
            "embeddings": report_spec.record(self.embeddings),
            "claims": report_spec.record(self.claims),
            "training": report_spec.record(self.training),
            "episodes": report_spec.record(self.episodes),
            **({"eval_curves": list(self.eval_curves)} if self.eval_curves else {}),
        }


@dataclasses.dataclass(frozen=True)
class Reference:
    """Costs measured on a reference machine, for time estimates: env steps per second (all
    seeds of a run together, evaluation included) by run label, and compile seconds per run."""

    machine: str = ""
    compile_seconds: float = 0.0
    steps_per_second: Mapping[str, float] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass(frozen=True)
class Study:
    """A whole study specification."""

    name: str
    description: str
    seeds: int
    tasks: Mapping[str, Task]
    runs: tuple[Run, ...]
    evaluation: Evaluation = Evaluation()
    budgets: Mapping[str, Budget] = dataclasses.field(default_factory=dict)
    report: Report = Report()
    quick_minutes: float | None = None
    reference: Reference = Reference()

    def methods(self) -> list[str]:
        """Method names in the order of first appearance (their colours follow this order)."""
        return list(dict.fromkeys(run.method for run in self.runs))

    def budget(self, name: str) -> Budget:
        """The budget ``name``; a study without budgets has only the empty one of its own name."""
        if not self.budgets:
            return Budget(name)
        if name not in self.budgets:
            raise MarlaxError(f"study {self.name!r} has no budget {name!r}; it has {', '.join(self.budgets)}")
        return self.budgets[name]


def _check_keys(data: Any, allowed: tuple[str, ...], where: str) -> dict[str, Any]:
    if not isinstance(data, Mapping):
        raise MarlaxError(f"{where} must be a mapping, got {data!r}")
    for key in data:
        if key not in allowed:
            raise MarlaxError(
                f"unknown key {key!r} in {where}{suggest(str(key), allowed)}; allowed: {', '.join(allowed)}"
            )
    return dict(data)


def _strings(value: Any, where: str) -> tuple[str, ...]:
    """A list of ``KEY=VALUE`` overrides; nested lists (YAML anchors of shared settings) are
    flattened in order."""
    if value is None:
        return ()
    if isinstance(value, str) or not isinstance(value, (list, tuple)):
        raise MarlaxError(f"{where} must be a list of KEY=VALUE overrides, got {value!r}")
    out: list[str] = []
    for item in value:
        if isinstance(item, (list, tuple)):
            out.extend(_strings(item, where))
        elif not isinstance(item, str) or "=" not in item:
            raise MarlaxError(f"{where}: {item!r} is not a KEY=VALUE override")
        else:
            out.append(item)
    return tuple(out)


def _int(value: Any, where: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise MarlaxError(f"{where} must be an integer >= {minimum}, got {value!r}")
    return value


def _evaluation(data: Any, where: str) -> Evaluation | None:
    if data is None:
        return None
    data = _check_keys(data, ("episodes", "greedy", "periodic"), where)
    episodes = data.get("episodes")
    periodic = data.get("periodic")
    greedy = data.get("greedy")
    if greedy is not None and not isinstance(greedy, bool):
        raise MarlaxError(f"{where}.greedy must be true or false, got {greedy!r}")
    return Evaluation(
        None if episodes is None else _int(episodes, f"{where}.episodes", 1),
        greedy,
        None if periodic is None else _int(periodic, f"{where}.periodic", 0),
    )


def _runs(entries: Any, tasks: Mapping[str, Task]) -> tuple[Run, ...]:
    if not isinstance(entries, list) or not entries:
        raise MarlaxError("a study needs a non-empty list of runs")
    runs: list[Run] = []
    for i, entry in enumerate(entries):
        where = f"runs[{i}]"
        entry = _check_keys(entry, ("label", "task", "method", "preset", "overrides", "grid", "names"), where)
        task = entry.get("task")
        if task not in tasks:
            raise MarlaxError(f"{where}.task {task!r} is not one of the study's tasks ({', '.join(tasks)})")
        if not isinstance(entry.get("preset"), str):
            raise MarlaxError(f"{where} needs a preset (see `marlax presets`)")
        base = _strings(entry.get("overrides"), f"{where}.overrides")
        method = str(entry.get("method", "") or "")
        grid = entry.get("grid") or {}
        names = entry.get("names") or {}
        if not isinstance(grid, Mapping) or not isinstance(names, Mapping):
            raise MarlaxError(f"{where}.grid and {where}.names must be mappings")
        combos = grids.expand(grid) if grid else [[]]
        if "label" in entry and len(combos) > 1:
            raise MarlaxError(f"{where} sweeps a grid, so its labels are made from its values; drop label")
        shown = {
            key: {grids.value_text(v): str(name) for v, name in table.items()}
            for key, table in names.items()
            if isinstance(table, Mapping)
        }
        for combo in combos:
            parts = [method] if method else []
            for key, text in combo:
                parts.append(shown.get(key, {}).get(text) or f"{key}={text}")
            name = " ".join(parts) or entry["preset"]
            label = str(entry.get("label") or grids.slug(f"{task}-{name}"))
            runs.append(Run(label, task, name, entry["preset"], base + tuple(grids.overrides(combo))))
    labels = [r.label for r in runs]
    duplicate = next((x for x in labels if labels.count(x) > 1), None)
    if duplicate is not None:
        raise MarlaxError(f"two runs of the study have the label {duplicate!r}; give them distinct methods")
    pairs = [(r.task, r.method) for r in runs]
    twice = next((p for p in pairs if pairs.count(p) > 1), None)
    if twice is not None:
        raise MarlaxError(f"two runs of the study are method {twice[1]!r} on task {twice[0]!r}")
    return tuple(runs)


def _budgets(data: Any, tasks: Mapping[str, Task], labels: tuple[str, ...] = ()) -> dict[str, Budget]:
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise MarlaxError("budgets must be a mapping of budget names (quick, full) to budgets")
    out = {}
    for name, body in data.items():
        where = f"budgets.{name}"
        body = _check_keys(
            body or {}, ("seeds", "overrides", "tasks", "evaluation", "only", "description"), where
        )
        per_task = body.get("tasks") or {}
        if not isinstance(per_task, Mapping):
            raise MarlaxError(f"{where}.tasks must map task names to overrides")
        for task in per_task:
            if task not in tasks:
                raise MarlaxError(f"{where}.tasks names {task!r}, which is not a task of the study")
        seeds = body.get("seeds")
        only = body.get("only") or []
        if not isinstance(only, list) or not only and "only" in body:
            raise MarlaxError(f"{where}.only must be a non-empty list of task names and run labels")
        for item in only:
            if item not in tasks and item not in labels:
                raise MarlaxError(f"{where}.only names {item!r}, which is neither a task nor a run label")
        out[str(name)] = Budget(
            str(name),
            None if seeds is None else _int(seeds, f"{where}.seeds", 1),
            _strings(body.get("overrides"), f"{where}.overrides"),
            {t: _strings(v, f"{where}.tasks.{t}") for t, v in per_task.items()},
            _evaluation(body.get("evaluation"), f"{where}.evaluation"),
            tuple(str(x) for x in only),
            str(body.get("description") or ""),
        )
    if out and not {"quick", "full"} <= set(out):
        raise MarlaxError("a study with budgets needs both a quick and a full budget")
    return out


TABLE_KEYS = ("title", "metrics", "tasks")


def _report(
    data: Any, tasks: Mapping[str, Task] | None = None, pairs: tuple[tuple[str, str], ...] = ()
) -> Report:
    if data is None:
        return Report()
    extra = ("sweeps", "step_times", "embeddings", "claims", "training", "episodes", "eval_curves")
    data = _check_keys(data, ("tables", "curves", "blocks", *extra), "report")
    curves = data.get("curves", "eval")
    if curves not in CURVES:
        raise MarlaxError(f"report.curves must be one of {', '.join(CURVES)}, got {curves!r}")
    tables = Report().tables
    if data.get("tables") is not None:
        if not isinstance(data["tables"], list):
            raise MarlaxError("report.tables must be a list of {title, metrics}")
        tables = tuple(
            Table(
                str(t.get("title", "Results")),
                tuple(str(m) for m in t.get("metrics") or ()),
                tuple(str(x) for x in t.get("tasks") or ()),
            )
            for t in (_check_keys(t, TABLE_KEYS, "report.tables[]") for t in data["tables"])
        )
    from marlax.analysis.metrics import check_metric

    for table in tables:
        for task in table.tasks:
            if tasks and task not in tasks:
                raise MarlaxError(
                    f"report table {table.title!r} names task {task!r}, which is not the study's"
                )
        for metric in table.metrics:
            check_metric(metric)
    tasks = tasks or {}
    return Report(
        tables,
        curves,
        _blocks(data.get("blocks")),
        report_spec.sweeps(data.get("sweeps"), tasks),
        report_spec.step_times(data.get("step_times"), tasks),
        report_spec.embeddings(data.get("embeddings")),
        report_spec.claims(data.get("claims"), tasks),
        report_spec.training(data.get("training"), tasks),
        report_spec.episodes(data.get("episodes"), tasks, pairs),
        _eval_curves(data.get("eval_curves")),
    )


def _eval_curves(data: Any) -> tuple[str, ...]:
    """``report.eval_curves``: world metrics (``world:KEY``) drawn over training like the return."""
    if data is None:
        return ()
    if not isinstance(data, list) or not all(isinstance(x, str) and x.startswith("world:") for x in data):
        raise MarlaxError(f"report.eval_curves must be a list of world:KEY metrics, got {data!r}")
    return tuple(data)


def _blocks(data: Any) -> Blocks | None:
    if data is None:
        return None
    data = _check_keys(data, ("updates", "metric", "unit"), "report.blocks")
    for key in ("metric", "unit"):
        if key in data and (not isinstance(data[key], str) or not data[key]):
            raise MarlaxError(f"report.blocks.{key} must be a name, got {data[key]!r}")
    return Blocks(
        _int(data.get("updates"), "report.blocks.updates", 1),
        data.get("metric", "episode_return"),
        data.get("unit", "updates"),
    )


def _reference(data: Any) -> Reference:
    if data is None:
        return Reference()
    data = _check_keys(data, ("machine", "compile_seconds", "steps_per_second"), "reference")
    rates = data.get("steps_per_second") or {}
    if not isinstance(rates, Mapping):
        raise MarlaxError("reference.steps_per_second must map run labels to env steps per second")
    return Reference(
        str(data.get("machine", "")),
        float(data.get("compile_seconds", 0.0)),
        {str(k): float(v) for k, v in rates.items()},
    )


def from_dict(data: Mapping[str, Any], name: str, description: str = "") -> Study:
    """Validate a parsed study file (see the module docstring for its keys)."""
    allowed = (
        "description",
        "seeds",
        "quick_minutes",
        "tasks",
        "runs",
        "evaluation",
        "budgets",
        "report",
        "reference",
    )
    # Top-level ``x-...`` keys only hold YAML anchors that the runs refer to.
    data = {k: v for k, v in data.items() if not str(k).startswith("x-")}
    data = _check_keys(data, allowed, f"study {name!r}")
    raw_tasks = data.get("tasks")
    if not isinstance(raw_tasks, Mapping) or not raw_tasks:
        raise MarlaxError(f"study {name!r} needs tasks: a mapping of task names to {{title: ...}}")
    tasks = {}
    for task, body in raw_tasks.items():
        body = _check_keys(body or {}, ("title",), f"tasks.{task}")
        tasks[str(task)] = Task(str(task), str(body.get("title", task)))
    minutes = data.get("quick_minutes")
    runs = _runs(data.get("runs"), tasks)
    return Study(
        name=name,
        description=str(data.get("description") or description),
        seeds=_int(data.get("seeds", 3), "seeds", 1),
        tasks=tasks,
        runs=runs,
        evaluation=_evaluation(data.get("evaluation"), "evaluation") or Evaluation(),
        budgets=_budgets(data.get("budgets"), tasks, tuple(r.label for r in runs)),
        report=_report(data.get("report"), tasks, tuple((r.task, r.method) for r in runs)),
        quick_minutes=None if minutes is None else float(minutes),
        reference=_reference(data.get("reference")),
    )


def _folder():
    return importlib.resources.files("marlax") / "studies"


def _first_line(text: str) -> str:
    first = text.splitlines()[0] if text else ""
    return first.lstrip("# ").strip() if first.startswith("#") else ""


def available() -> dict[str, str]:
    """``{name: description}`` of every bundled study."""
    out = {}
    for entry in sorted(_folder().iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".yaml"):
            out[entry.name[:-5]] = _first_line(entry.read_text())
    return out


def parse(text: str, name: str) -> Study:
    """A study from YAML text (its first-line comment is the default description)."""
    try:
        data = parse_yaml(text) or {}
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        line = f" (line {mark.line + 1})" if mark is not None else ""
        raise MarlaxError(f"study {name!r} is not valid YAML{line}") from None
    return from_dict(data, name, _first_line(text))


def load(name: str) -> Study:
    """The bundled study ``name``, or the study in the YAML file at path ``name``."""
    path = pathlib.Path(name)
    if name.endswith((".yaml", ".yml")) or path.is_file():
        if not path.is_file():
            raise MarlaxError(f"study file {name!r} does not exist")
        return parse(path.read_text(), path.stem)
    names = available()
    if name not in names:
        raise MarlaxError(f"unknown study {name!r}{suggest(name, names)}; see `marlax reproduce --list`")
    return parse((_folder() / f"{name}.yaml").read_text(), name)
