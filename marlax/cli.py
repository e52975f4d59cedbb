"""The ``marlax`` command: train, eval, render, envs, presets.

Bad input never produces a traceback: a :class:`~marlax.errors.MarlaxError`
prints one line naming what is wrong and what is allowed, and exits with 2.
"""

from __future__ import annotations

import os
import sys
from typing import Annotated

import typer

from marlax import hostflags
from marlax.deploy.cli import register as register_deploy_commands
from marlax.studies.cli import register as register_study_commands

app = typer.Typer(
    add_completion=False,
    no_args_is_help=False,
    pretty_exceptions_enable=False,
    help="JAX-native cooperative multi-agent reinforcement learning.",
)


def _config_help() -> str:
    from marlax.experiment.config import sections

    lines = ["Config fields (set any with --set KEY=VALUE):"]
    for title, rows in sections():
        lines += ["", f"{title}:"] + [f"  {key} = {default}: {text}" for key, default, text in rows]
    lines += ["", "  env.options.NAME = ...: any option of the environment (see `marlax envs --options ID`)"]
    return "\n\n".join(["\b\n" + "\n".join(lines)])


@app.command(epilog=_config_help())
def train(
    target: Annotated[
        str | None, typer.Argument(help="preset name (see `marlax presets`) or a run directory to resume")
    ] = None,
    set_: Annotated[
        list[str] | None, typer.Option("--set", help="override a config field: KEY=VALUE (repeatable)")
    ] = None,
    seeds: Annotated[
        int | None, typer.Option(help="number of seeds (shorthand for --set train.seeds=N)")
    ] = None,
    run_dir: Annotated[
        str | None, typer.Option(help="where to write the run (default runs/PRESET-TIME)")
    ] = None,
    quiet: Annotated[bool, typer.Option(help="no progress bar")] = False,
) -> None:
    """Train a preset (default: IPPO, full sharing, simple_spread with 3 agents), or resume a run."""
    import time

    hostflags.use_compile_cache()

    from marlax.experiment import runner
    from marlax.experiment.config import from_dict
    from marlax.experiment.presets import available
    from marlax.experiment.rundir import RunDir

    looks_like_dir = target is not None and (os.sep in target or os.path.isdir(target))
    if looks_like_dir and target not in available():
        if set_ or seeds is not None:
            raise_error("a run is resumed with its own config; --set and --seeds apply to new runs only")
        run = RunDir(target).require_run()
        data = run.config()
        preset = data.pop("preset", "")
        config = from_dict(data)
    else:
        config, preset = runner.resolve(target, set_, seeds)
        run = RunDir(run_dir or os.path.join("runs", f"{preset}-{time.strftime('%Y%m%d-%H%M%S')}"))
        if run.is_run():
            raise_error(f"{str(run.path)!r} already holds a run; resume it with `marlax train {run.path}`")
    typer.echo(f"run directory: {run.path}")
    try:
        summary = runner.train(config, run, preset, progress=not quiet, log=typer.echo)
    except runner.TrainingDiverged as err:
        typer.echo(f"error: {err}", err=True)
        raise typer.Exit(1) from None
    except KeyboardInterrupt:
        typer.echo(
            f"\ninterrupted; the last checkpoint is kept. Resume with `marlax train {run.path}`", err=True
        )
        raise typer.Exit(130) from None
    if summary.get("finished"):
        typer.echo(f"summary: {run.path / 'summary.json'}")


@app.command("eval")
def eval_(
    run_dir: Annotated[str, typer.Argument(help="a run directory")],
    episodes: Annotated[int, typer.Option(min=1, help="episodes per seed")] = 64,
    greedy: Annotated[bool, typer.Option(help="most likely action instead of sampling")] = False,
    in_reference: Annotated[
        bool,
        typer.Option(help="also play the episodes in the reference package's own environment (mpe2, ...)"),
    ] = False,
) -> None:
    """Evaluate a run's latest checkpoint against uniform random actions (and, with --in-reference,
    inside the reference package's environment, beside marlax's world)."""
    import json

    hostflags.use_compile_cache()

    from marlax import policy
    from marlax.experiment import runner

    loaded = policy.load(run_dir)
    if in_reference:
        from marlax.interop import reference_eval

        reference_eval.reference_name(loaded.config.env.id)  # a world without one fails before evaluating
    mode = "greedy" if greedy else "sample"
    out = {}
    for m in (mode, "random"):
        res = runner.evaluate_policy(loaded.config, loaded.env, loaded.policy, loaded.params, episodes, m)
        per_seed = res["return"].mean(axis=1)
        out[m] = {
            "return_mean": float(per_seed.mean()),
            "return_std": float(per_seed.std()),
            "per_seed": [round(float(x), 4) for x in per_seed],
        }
        if in_reference and m == mode:
            out["in_reference"] = reference_eval.compare(loaded, episodes, mode, ours=res["return"])
    # The agent -> parameter set assignment it acts with (for seps, the one its pre-training found).
    out["sharing"] = {"scheme": loaded.config.sharing.scheme, "groups": list(loaded.policy.assignment.groups)}
    typer.echo(json.dumps(out, indent=2))


@app.command()
def render(
    run_dir: Annotated[str, typer.Argument(help="a run directory")],
    gif: Annotated[bool, typer.Option(help="write an animated GIF of one episode")] = False,
    seed_index: Annotated[int, typer.Option(min=0, help="which trained seed to show")] = 0,
    greedy: Annotated[bool, typer.Option(help="most likely action instead of sampling")] = False,
) -> None:
    """Render one episode of a trained policy (final frame PNG, or a GIF with --gif)."""
    hostflags.use_compile_cache()
    from marlax import policy
    from marlax.analysis.render import render_episode
    from marlax.experiment.rundir import RunDir

    run = RunDir(run_dir)
    loaded = policy.load(run.path)
    if seed_index >= loaded.config.train.seeds:
        raise_error(
            f"--seed-index {seed_index} is out of range; the run has {loaded.config.train.seeds} seeds"
        )
    path = render_episode(
        loaded.env, loaded.policy, loaded.params, seed_index, run.videos, gif=gif, greedy=greedy
    )
    typer.echo(f"wrote {path}")


@app.command()
def envs(
    options: Annotated[str | None, typer.Option(help="show the options of this environment id")] = None,
) -> None:
    """List the registered environments (or one environment's options)."""
    from rich.console import Console
    from rich.table import Table

    from marlax.envs.core import env_options, option_docs, registered

    table = Table("id", "description") if options is None else Table("option", "default", "description")
    if options is None:
        for env_id, text in registered().items():
            table.add_row(env_id, text)
    else:
        docs = option_docs(options)  # from the world's docstrings (Args: sections)
        for name, param in env_options(options).items():
            table.add_row(name, repr(param.default), docs.get(name, ""))
    Console().print(table)


@app.command()
def presets() -> None:
    """List the bundled presets."""
    from rich.console import Console
    from rich.table import Table

    from marlax.experiment.presets import available

    table = Table("preset", "description")
    for name, text in available().items():
        table.add_row(name, text)
    Console().print(table)


demos_app = typer.Typer(help="Demonstrations for the backward curriculum (docs/curriculum.md).")
app.add_typer(demos_app, name="demos")


@demos_app.command("record")
def demos_record(
    target: Annotated[str, typer.Argument(help="an environment id or a preset (its world)")],
    by: Annotated[str, typer.Option(help="'script' (the world's demonstration script) or a run directory")],
    out: Annotated[str, typer.Option(help="the demonstrations file to write (.npz)")],
    episodes: Annotated[int, typer.Option(min=1, help="episodes to record")] = 64,
    option: Annotated[
        list[str] | None, typer.Option("--option", help="a world option: KEY=VALUE (repeatable)")
    ] = None,
    seed: Annotated[int, typer.Option(min=0, help="seed of the recorded episodes")] = 0,
    greedy: Annotated[bool, typer.Option(help="a run's most likely action instead of sampling")] = False,
    seed_index: Annotated[int, typer.Option(min=0, help="which of a run's seeds plays")] = 0,
) -> None:
    """Record demonstrations of a world, played by its script or by a trained run."""
    import json

    from marlax.experiment.demos import record

    summary = record(target, by, episodes, out, option, seed=seed, greedy=greedy, seed_index=seed_index)
    typer.echo(json.dumps(summary))


register_study_commands(app)
register_deploy_commands(app)


def raise_error(message: str) -> None:
    from marlax.errors import MarlaxError

    raise MarlaxError(message)


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the app, turning configuration errors into one line and exit code 2."""
    hostflags.configure()
    from marlax.errors import MarlaxError

    try:
        # Without standalone mode click returns a command's exit code (typer.Exit) instead of raising.
        code = app(args=argv, standalone_mode=False)
    except MarlaxError as err:
        typer.echo(f"error: {err}", err=True)
        return 2
    except typer.Exit as exit_:
        return exit_.exit_code
    except typer.Abort:
        typer.echo("aborted", err=True)
        return 130
    except Exception as err:
        if not _is_usage_error(err):
            raise
        typer.echo(f"error: {err.format_message()} (see `marlax --help`)", err=True)  # type: ignore[attr-defined]
        return 2
    return code if isinstance(code, int) else 0


def _is_usage_error(err: BaseException) -> bool:
    """Whether ``err`` is a command-line usage error (an unknown option, a missing argument).

    Found by class name because typer raised ``click``'s exceptions until 0.28 and raises those of
    its own vendored copy (``typer._click``) from 0.29, which no longer depends on ``click``.
    """
    return any(cls.__name__ == "ClickException" for cls in type(err).__mro__)


if __name__ == "__main__":
    sys.exit(main())
