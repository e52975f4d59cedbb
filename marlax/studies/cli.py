"""The ``reproduce``, ``sweep`` and ``report`` commands (registered on the ``marlax`` app by
:func:`register`).

Bad input raises :class:`~marlax.errors.MarlaxError`, which the ``marlax`` entry
point prints as one line with exit status 2. A study with failed runs exits with
1 after writing its report; an interrupted one with 130 (run the same command
again to go on).
"""

from __future__ import annotations

import hashlib
import json
from typing import Annotated

import typer

EXECUTORS = ("local", "ray")

ExecutorOption = Annotated[
    str, typer.Option(help="where runs train: local (this process, one after another) or ray")
]
AddressOption = Annotated[
    str | None,
    typer.Option(help="Ray cluster to join (auto: the running one); default: start a local Ray instance"),
]
CpusOption = Annotated[
    int | None,
    typer.Option(min=1, help="Ray: CPUs (and XLA devices) per run (default: this machine's cores)"),
]
OutOption = Annotated[str | None, typer.Option(help="the study directory (a second call resumes it)")]
QuietOption = Annotated[bool, typer.Option(help="no progress bar")]


def _executor(name: str, address: str | None, cpus_per_run: int | None):
    from marlax.errors import MarlaxError

    if name not in EXECUTORS:
        raise MarlaxError(f"--executor {name!r} is not one of {', '.join(EXECUTORS)}")
    if name == "local":
        if address is not None or cpus_per_run is not None:
            raise MarlaxError("--address and --cpus-per-run apply to --executor ray only")
        from marlax.studies.local import LocalExecutor

        return LocalExecutor()
    from marlax.studies.ray_executor import RayExecutor

    return RayExecutor(address=address, cpus_per_run=cpus_per_run)


def _run(opened, executor, quiet: bool) -> None:
    from marlax.studies import study

    typer.echo(opened.summary_line())
    typer.echo(f"study directory: {opened.directory.path}")
    try:
        result = study.run(opened, executor, progress=not quiet, log=typer.echo)
    except KeyboardInterrupt:
        typer.echo(
            "\ninterrupted; finished runs are kept and the interrupted one resumes from its last checkpoint: "
            "run the same command again",
            err=True,
        )
        raise typer.Exit(130) from None
    typer.echo(f"report: {result.report}")
    if result.failed:
        typer.echo(f"{len(result.failed)} of {len(opened.planned)} runs did not finish:", err=True)
        for label, reason in result.failed.items():
            typer.echo(f"  {label}: {reason}", err=True)
        raise typer.Exit(1)


def _list() -> None:
    from marlax.studies import spec as specs
    from marlax.studies.estimate import run_seconds
    from marlax.studies.plan import plan, total_steps
    from marlax.studies.progress import duration

    for name, text in specs.available().items():
        study = specs.load(name)
        typer.echo(f"{name}: {text}")
        for budget in study.budgets or (name,):
            planned = plan(study, budget)
            times = [run_seconds(p, study.reference, planned) for p in planned]
            seeds = "/".join(map(str, sorted({p.job.seeds for p in planned})))
            line = f"  {budget}: {len(planned)} runs x {seeds} seeds, {total_steps(planned):,} env steps"
            if times and all(times):
                line += f"; estimated {duration(sum(t for t in times if t))}"
            if budget == "quick" and study.quick_minutes:
                line += f" (stated: under {study.quick_minutes:g} min on a 2-core CPU)"
            typer.echo(line)
            if budget not in ("quick", "full") and study.budgets[budget].description:
                typer.echo(f"    {study.budgets[budget].description}")


def reproduce(
    name: Annotated[
        str | None, typer.Argument(help="a bundled study (see --list) or a study YAML file")
    ] = None,
    quick: Annotated[bool, typer.Option(help="the quick budget (default: the paper's full budget)")] = False,
    budget: Annotated[
        str | None, typer.Option(help="a budget of the study by name (see --list); --quick is --budget quick")
    ] = None,
    seeds: Annotated[int | None, typer.Option(min=1, help="seeds per run (default: the budget's)")] = None,
    out: OutOption = None,
    executor: ExecutorOption = "local",
    address: AddressOption = None,
    cpus_per_run: CpusOption = None,
    list_: Annotated[
        bool, typer.Option("--list", help="list the studies with their quick-budget times")
    ] = False,
    quiet: QuietOption = False,
) -> None:
    """Run a study (its runs, then its report); a second call on the same --out goes on where it stopped."""
    from marlax import hostflags
    from marlax.errors import MarlaxError

    if list_:
        _list()
        return
    if name is None:
        raise MarlaxError("name a study (see `marlax reproduce --list`)")
    hostflags.use_compile_cache()
    from marlax.studies import spec as specs
    from marlax.studies.study import open_study

    study = specs.load(name)
    if quick and budget not in (None, "quick"):
        raise MarlaxError(f"--quick and --budget {budget} name two budgets; give one")
    budget = "quick" if quick else budget or "full"
    if not study.budgets:
        if budget != "full":
            raise MarlaxError(f"study {study.name!r} has no budgets; drop --quick and --budget")
        budget = study.name
    study.budget(budget)  # an unknown name is a one-line error naming the study's budgets
    suffix = (f"-{budget}" if study.budgets else "") + (f"-{seeds}seeds" if seeds else "")
    folder = out or f"runs/studies/{study.name}{suffix}"
    runner = _executor(executor, address, cpus_per_run)
    _run(open_study(study, folder, budget, seeds, executor), runner, quiet)


def sweep(
    preset: Annotated[str, typer.Argument(help="the preset every run starts from (see `marlax presets`)")],
    grid: Annotated[
        list[str] | None,
        typer.Option("--grid", help="KEY=V1,V2,...: values to sweep (repeatable; every combination runs)"),
    ] = None,
    set_: Annotated[
        list[str] | None, typer.Option("--set", help="override a config field for every run: KEY=VALUE")
    ] = None,
    seeds: Annotated[int | None, typer.Option(min=1, help="seeds per run (default: the preset's)")] = None,
    periodic: Annotated[
        int, typer.Option(min=0, help="evaluations during training, for curves and AUC (0: final only)")
    ] = 10,
    out: OutOption = None,
    executor: ExecutorOption = "local",
    address: AddressOption = None,
    cpus_per_run: CpusOption = None,
    quiet: QuietOption = False,
) -> None:
    """Sweep a grid of config values over one preset (the study machinery, for an ad-hoc grid)."""
    from marlax import hostflags
    from marlax.errors import MarlaxError

    if not grid:
        raise MarlaxError("give at least one --grid KEY=V1,V2")
    hostflags.use_compile_cache()
    from marlax.studies.grid import parse_option
    from marlax.studies.study import open_study

    axes = dict(parse_option(text) for text in grid)
    study = ad_hoc(preset, axes, list(set_ or []), seeds, periodic)
    digest = hashlib.sha1(json.dumps([preset, axes, set_ or [], seeds, periodic]).encode()).hexdigest()[:8]
    folder = out or f"runs/studies/{study.name}-{digest}"
    runner = _executor(executor, address, cpus_per_run)
    _run(open_study(study, folder, study.name, seeds, executor), runner, quiet)


def ad_hoc(
    preset: str, axes: dict[str, list[str]], overrides: list[str], seeds: int | None, periodic: int = 10
):
    """The study of ``marlax sweep``: one task (the preset), one method per grid point, ``periodic``
    evaluations during training."""
    from marlax.experiment import runner
    from marlax.studies import spec as specs

    config, name = runner.resolve(preset, overrides, seeds)  # validates the preset and overrides now
    data = {
        "seeds": config.train.seeds,
        "tasks": {name: {"title": name}},
        "runs": [{"task": name, "preset": name, "overrides": overrides, "grid": axes}],
        "evaluation": {"periodic": periodic},
    }
    grid_text = " x ".join(f"{k} ({len(v)})" for k, v in axes.items())
    return specs.from_dict(data, f"sweep-{name}", f"sweep of {grid_text} on preset {name}")


def report(
    directory: Annotated[str, typer.Argument(help="a study directory (or a folder of run directories)")],
) -> None:
    """Write the report (report.md and figures/) of a study directory from its runs' files."""
    from marlax.analysis.report import write

    typer.echo(f"wrote {write(directory)}")


def register(app: typer.Typer) -> None:
    """Add ``reproduce``, ``sweep`` and ``report`` to the ``marlax`` app."""
    app.command()(reproduce)
    app.command()(sweep)
    app.command()(report)
