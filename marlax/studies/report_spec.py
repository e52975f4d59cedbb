"""The report options beyond tables, curves and blocks: sweeps, step times, embeddings, claims,
training metrics and episodes.

In a study file's ``report`` section::

    sweeps:                      # a metric against a swept value, one figure each
      - title: "Max return against colours"
        metric: max_return       # any table metric, or step_time (µs per env step)
        xlabel: colours
        tasks: {bpsh-1col: 1, bpsh-2col: 2}      # x of each task: one line per method
      - title: "Max return against K"
        metric: max_return
        xlabel: K
        methods: {SePS K=1: 1, SePS K=2: 2}      # x of each method: one line per task
    step_times: {title: "Wall time per step"}    # a bar per task and method
    embeddings: {title: "Encoder means", methods: [SePS]}   # seps.json of these methods' runs
    claims:                      # statements checked against the runs
      - claim: "NoPS fails on C-RWARE (2)"
        checks:
          - {below: [crware8, NoPS], than: [crware8, SePS]}

    training:                    # metrics.csv columns against env steps, one figure per task
      - title: "Team rewards"
        metrics: [predators_episode_return, prey_episode_return]
        tasks: [tracking]        # default: every task
    episodes:                    # one episode of a finished run: a GIF (and the world's trajectory)
      - {task: coverage, method: PPO, title: "5x5 map", greedy: true, seed: 0}

Checks (``metric`` defaults to ``max_return``; a point is ``[task, method]``):

* ``below: A, than: B``: A's mean + std < B's mean - std (the ± 1 std ranges are apart);
* ``at_least: A, than: B``: A's mean >= B's mean - B's std;
* ``best: METHOD`` (``tasks:`` list, default every task; ``among:`` methods, default all): on
  each task run, METHOD's mean + std reaches the best mean (the tables' bold or dagger);
* ``ratio: A, to: B, between: [LOW, HIGH]``: LOW <= A's mean / B's mean <= HIGH.

``than_metric`` gives B a metric of its own (e.g. ``metric: random_return, than_metric:
final_return`` with A = B: the trained policy against the uniform random one of the same runs).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Collection, Mapping
from typing import Any

from marlax.errors import MarlaxError

STEP_TIME = "step_time"
CHECKS = ("below", "at_least", "best", "ratio")


@dataclasses.dataclass(frozen=True)
class Sweep:
    """A metric against a swept value: ``tasks`` maps task -> x (one line per method, ``lines``
    picks the methods) or ``methods`` maps method -> x (one line per task, ``lines`` picks them)."""

    title: str
    metric: str
    xlabel: str
    tasks: Mapping[str, float] = dataclasses.field(default_factory=dict)
    methods: Mapping[str, float] = dataclasses.field(default_factory=dict)
    lines: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True)
class StepTimes:
    """A bar chart of µs per environment step per task (``tasks``, default all) and method."""

    title: str = "Wall time per environment step"
    tasks: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True)
class Embeddings:
    """The SePS encoder means of each task's runs of ``methods`` (from ``seps.json``), in 2-D."""

    title: str = "Encoder means"
    methods: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True)
class Training:
    """A figure per task (``tasks``, default all) of ``metrics.csv`` columns against env steps:
    one curve per method and listed column the method's run has (mean ± 1 std across seeds)."""

    title: str
    metrics: tuple[str, ...]
    tasks: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True)
class Episode:
    """One episode of the run of ``method`` on ``task``, played by its trained seed index
    ``seed`` (``"best"``: the seed with the highest final evaluation return) with greedy (or
    sampled) actions, None: the run's evaluation mode."""

    task: str
    method: str
    title: str = ""
    greedy: bool | None = None
    seed: int | str = 0


@dataclasses.dataclass(frozen=True)
class Check:
    """One comparison (see the module docstring): ``kind`` and its points, tasks and bounds."""

    kind: str
    metric: str = "max_return"
    a: tuple[str, str] | None = None
    b: tuple[str, str] | None = None
    method: str = ""
    tasks: tuple[str, ...] = ()
    among: tuple[str, ...] = ()
    between: tuple[float, float] | None = None
    than_metric: str = ""  # B's metric when it differs from A's (below, at_least, ratio)


@dataclasses.dataclass(frozen=True)
class Claim:
    """A statement and the checks that must all hold for the runs to agree with it."""

    claim: str
    checks: tuple[Check, ...]


def _mapping(data: Any, allowed: tuple[str, ...], where: str) -> dict[str, Any]:
    if not isinstance(data, Mapping):
        raise MarlaxError(f"{where} must be a mapping, got {data!r}")
    unknown = [k for k in data if k not in allowed]
    if unknown:
        raise MarlaxError(f"unknown key {unknown[0]!r} in {where}; allowed: {', '.join(allowed)}")
    return dict(data)


def _names(value: Any, where: str) -> tuple[str, ...]:
    if value is None:
        return ()
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise MarlaxError(f"{where} must be a list of names, got {value!r}")
    return tuple(value)


def _check_metric(metric: Any, where: str, allow_time: bool = True) -> str:
    from marlax.analysis.metrics import check_metric

    if not isinstance(metric, str):
        raise MarlaxError(f"{where}.metric must be a name, got {metric!r}")
    if not (allow_time and metric == STEP_TIME):
        check_metric(metric)
    return metric


def _xs(value: Any, where: str) -> dict[str, float]:
    if not isinstance(value, Mapping) or not value:
        raise MarlaxError(f"{where} must map names to x values")
    out = {}
    for name, x in value.items():
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise MarlaxError(f"{where}.{name} must be a number, got {x!r}")
        out[str(name)] = float(x)
    return out


def sweeps(data: Any, tasks: Mapping[str, Any]) -> tuple[Sweep, ...]:
    """Parse ``report.sweeps``."""
    if data is None:
        return ()
    if not isinstance(data, list):
        raise MarlaxError("report.sweeps must be a list of {title, metric, xlabel, tasks or methods}")
    out = []
    for i, body in enumerate(data):
        where = f"report.sweeps[{i}]"
        body = _mapping(body, ("title", "metric", "xlabel", "tasks", "methods", "lines"), where)
        if ("tasks" in body) == ("methods" in body):
            raise MarlaxError(f"{where} needs exactly one of tasks (task -> x) or methods (method -> x)")
        by_task = _xs(body["tasks"], f"{where}.tasks") if "tasks" in body else {}
        for task in by_task:
            if task not in tasks:
                raise MarlaxError(f"{where}.tasks names {task!r}, which is not a task of the study")
        out.append(
            Sweep(
                str(body.get("title", "Sweep")),
                _check_metric(body.get("metric", "max_return"), where),
                str(body.get("xlabel", "x")),
                by_task,
                _xs(body["methods"], f"{where}.methods") if "methods" in body else {},
                _names(body.get("lines"), f"{where}.lines"),
            )
        )
    return tuple(out)


def step_times(data: Any, tasks: Mapping[str, Any]) -> StepTimes | None:
    """Parse ``report.step_times``."""
    if data is None:
        return None
    body = _mapping(data, ("title", "tasks"), "report.step_times")
    chosen = _names(body.get("tasks"), "report.step_times.tasks")
    for task in chosen:
        if task not in tasks:
            raise MarlaxError(f"report.step_times.tasks names {task!r}, which is not a task of the study")
    return StepTimes(str(body.get("title", StepTimes.title)), chosen)


def embeddings(data: Any) -> Embeddings | None:
    """Parse ``report.embeddings``."""
    if data is None:
        return None
    body = _mapping(data, ("title", "methods"), "report.embeddings")
    return Embeddings(
        str(body.get("title", Embeddings.title)), _names(body.get("methods"), "report.embeddings")
    )


def _entries(data: Any, key: str, shape: str) -> list[Any]:
    if data is None:
        return []
    if not isinstance(data, list):
        raise MarlaxError(f"report.{key} must be a list of {shape}, got {data!r}")
    return data


def _task(task: Any, where: str, tasks: Mapping[str, Any]) -> str:
    if task not in tasks:
        raise MarlaxError(
            f"{where} names task {task!r}, which is not a task of the study ({', '.join(tasks)})"
        )
    return str(task)


def training(data: Any, tasks: Mapping[str, Any]) -> tuple[Training, ...]:
    """Parse ``report.training``."""
    out = []
    for i, body in enumerate(_entries(data, "training", "{title, metrics, tasks}")):
        where = f"report.training[{i}]"
        body = _mapping(body, ("title", "metrics", "tasks"), where)
        metrics = _names(body.get("metrics"), f"{where}.metrics")
        if not metrics:
            raise MarlaxError(f"{where} needs metrics: a non-empty list of metrics.csv column names")
        chosen = tuple(_task(t, f"{where}.tasks", tasks) for t in _names(body.get("tasks"), f"{where}.tasks"))
        out.append(Training(str(body.get("title", "Training metrics")), metrics, chosen))
    return tuple(out)


def episodes(
    data: Any, tasks: Mapping[str, Any], pairs: Collection[tuple[str, str]] = ()
) -> tuple[Episode, ...]:
    """Parse ``report.episodes``; with ``pairs`` (the study's ``(task, method)`` runs) each entry
    must name one of them."""
    out = []
    for i, body in enumerate(_entries(data, "episodes", "{task, method, title, greedy, seed}")):
        where = f"report.episodes[{i}]"
        body = _mapping(body, ("task", "method", "title", "greedy", "seed"), where)
        task = _task(body.get("task"), where, tasks)
        method = body.get("method")
        if not isinstance(method, str) or not method:
            raise MarlaxError(f"{where} needs method: the name of a method run on task {task!r}")
        if pairs and (task, method) not in pairs:
            run = sorted(m for t, m in pairs if t == task)
            raise MarlaxError(
                f"{where}: no run of method {method!r} on task {task!r}; it has {', '.join(run)}"
            )
        greedy = body.get("greedy")
        if greedy is not None and not isinstance(greedy, bool):
            raise MarlaxError(f"{where}.greedy must be true or false, got {greedy!r}")
        seed = body.get("seed", 0)
        if seed != "best" and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
            raise MarlaxError(
                f"{where}.seed must be a seed index >= 0 (0: the run's first seed) or best, got {seed!r}"
            )
        out.append(Episode(task, method, str(body.get("title") or ""), greedy, seed))
    return tuple(out)


def _point(value: Any, where: str, tasks: Mapping[str, Any]) -> tuple[str, str]:
    if not (isinstance(value, list) and len(value) == 2 and all(isinstance(v, str) for v in value)):
        raise MarlaxError(f"{where} must be [task, method], got {value!r}")
    if value[0] not in tasks:
        raise MarlaxError(f"{where} names task {value[0]!r}, which is not a task of the study")
    return (value[0], value[1])


def _check(body: Any, where: str, tasks: Mapping[str, Any]) -> Check:
    keys = (*CHECKS, "than", "to", "metric", "than_metric", "tasks", "among", "between")
    body = _mapping(body, keys, where)
    kinds = [k for k in CHECKS if k in body]
    if len(kinds) != 1:
        raise MarlaxError(f"{where} needs exactly one of {', '.join(CHECKS)}")
    kind = kinds[0]
    metric = _check_metric(body.get("metric", "max_return"), where)
    if kind == "best":
        if not isinstance(body["best"], str):
            raise MarlaxError(f"{where}.best must be a method name, got {body['best']!r}")
        chosen = _names(body.get("tasks"), f"{where}.tasks")
        for task in chosen:
            if task not in tasks:
                raise MarlaxError(f"{where}.tasks names {task!r}, which is not a task of the study")
        return Check(kind, metric, method=body["best"], tasks=chosen, among=_names(body.get("among"), where))
    other = "to" if kind == "ratio" else "than"
    if other not in body:
        raise MarlaxError(f"{where}: {kind} needs {other}: [task, method]")
    between = None
    if kind == "ratio":
        bounds = body.get("between")
        if not (
            isinstance(bounds, list) and len(bounds) == 2 and all(isinstance(x, (int, float)) for x in bounds)
        ):
            raise MarlaxError(f"{where}: ratio needs between: [LOW, HIGH], got {bounds!r}")
        between = (float(bounds[0]), float(bounds[1]))
    return Check(
        kind,
        metric,
        _point(body[kind], f"{where}.{kind}", tasks),
        _point(body[other], f"{where}.{other}", tasks),
        between=between,
        than_metric=_check_metric(body["than_metric"], where) if "than_metric" in body else "",
    )


def claims(data: Any, tasks: Mapping[str, Any]) -> tuple[Claim, ...]:
    """Parse ``report.claims``."""
    if data is None:
        return ()
    if not isinstance(data, list):
        raise MarlaxError("report.claims must be a list of {claim, checks}")
    out = []
    for i, body in enumerate(data):
        where = f"report.claims[{i}]"
        body = _mapping(body, ("claim", "checks"), where)
        checks = body.get("checks")
        if not isinstance(body.get("claim"), str) or not isinstance(checks, list) or not checks:
            raise MarlaxError(f"{where} needs claim: TEXT and a non-empty list of checks")
        out.append(
            Claim(
                body["claim"], tuple(_check(c, f"{where}.checks[{j}]", tasks) for j, c in enumerate(checks))
            )
        )
    return tuple(out)


def record(value: Any) -> Any:
    """A JSON-ready form of a parsed option (dataclasses as dicts, tuples as lists)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: record(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, (list, tuple)):
        return [record(v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): record(v) for k, v in value.items()}
    return value
