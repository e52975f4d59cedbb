"""``marlax export`` and ``marlax deploy tracker|arena|robot|broker|demo``.

Each ``deploy`` part runs on its own, as it would on the machines of a real fleet, from one fleet
file (``docs/deployment.md``). The parts that run on a robot import no JAX; ``export`` and ``demo``
do (they load, train and export policies).
"""

from __future__ import annotations

import json
from typing import Annotated

import typer

deploy_app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="Run the deployed system's parts (tracker, arena, robot, broker) or the whole demo on loopback.",
)

Config = Annotated[str, typer.Option("--config", help="the fleet file (docs/deployment.md)")]
Xmpp = Annotated[
    str | None,
    typer.Option("--xmpp", help="HOST:PORT of an existing XMPP server, instead of the fleet file's"),
]


def export(
    run_dir: Annotated[str, typer.Argument(help="a run directory")],
    out: Annotated[str, typer.Option("--out", help="the export folder to write")],
    seed_index: Annotated[int, typer.Option(min=0, help="which trained seed to export")] = 0,
) -> None:
    """Export a run's actor as ONNX and plain arrays with a policy.json (docs/deployment.md)."""
    from marlax import hostflags

    hostflags.use_compile_cache()
    from marlax.deploy.export import export_run

    path = export_run(run_dir, out, seed=seed_index)
    typer.echo(f"wrote {path}")


@deploy_app.command()
def tracker(config: Config) -> None:
    """The tracker: camera frames in, authenticated positions out to every robot over UDP."""
    from marlax.deploy import fleet, tracker

    tracker.run(fleet.load(config))


@deploy_app.command()
def arena(config: Config) -> None:
    """The emulated arena: executes the drivers' commands, feeds the tracker camera frames."""
    from marlax.deploy import arena, fleet

    arena.run(fleet.load(config))


@deploy_app.command()
def robot(
    config: Config,
    name: Annotated[str, typer.Option(help="which robot of the fleet file")],
    xmpp: Xmpp = None,
) -> None:
    """One robot's agent: tasks from the broker, positions from the tracker, commands to its driver."""
    from marlax.deploy import fleet, robot_agent
    from marlax.deploy import xmpp as server

    robot_agent.run(server.with_xmpp(fleet.load(config), xmpp), name)


@deploy_app.command()
def broker(
    config: Config,
    tasks: Annotated[
        str | None, typer.Option(help="a YAML file of tasks (default: the fleet file's)")
    ] = None,
    episodes: Annotated[
        int | None, typer.Option(min=1, help="episodes of outbound, stay, return for every robot")
    ] = None,
    xmpp: Xmpp = None,
) -> None:
    """The broker: hands out tasks over FIPA-ACL and keeps the task log."""
    from marlax.deploy import broker, fleet
    from marlax.deploy import xmpp as server

    broker.run(server.with_xmpp(fleet.load(config), xmpp), tasks_file=tasks, episodes=episodes)


@deploy_app.command()
def demo(
    episodes: Annotated[int, typer.Option(min=1, help="episodes: bases to goals, stay, back to bases")] = 20,
    loss: Annotated[float, typer.Option(min=0.0, max=0.9, help="share of camera frames lost")] = 0.0,
    latency_ms: Annotated[float, typer.Option(min=0.0, help="delay of camera frames (ms)")] = 0.0,
    policy: Annotated[str, typer.Option(help="the policy family: maac (linear) or ppo (MLP)")] = "maac",
    out: Annotated[str | None, typer.Option(help="run folder (default runs/deploy-demo-TIME)")] = None,
    xmpp: Xmpp = None,
    retrain: Annotated[
        bool, typer.Option(help="train the policies again instead of using the cache")
    ] = False,
) -> None:
    """Train (or take from the cache) and export the outbound and return policies, start the XMPP
    server, tracker, broker, two robot agents and the arena as separate processes on loopback, and
    run the episodes. The last line printed is the result as one JSON object."""
    from marlax import hostflags

    hostflags.use_compile_cache()
    from marlax.deploy import demo as demo_

    result = demo_.run(
        episodes=episodes,
        loss=loss,
        latency_ms=latency_ms,
        family=policy,
        out=out,
        xmpp_address=xmpp,
        retrain=retrain,
        log=typer.echo,
    )
    typer.echo(json.dumps(result, sort_keys=True))


def register(app: typer.Typer) -> None:
    """Add ``export`` and the ``deploy`` group to the ``marlax`` app."""
    app.command()(export)
    app.add_typer(deploy_app, name="deploy")
