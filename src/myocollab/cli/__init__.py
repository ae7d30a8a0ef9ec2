"""The one command-line entry point, ``myocollab`` (also ``python -m myocollab``).

Each command group lives in its own module of this package and is registered here. Global
seeding and user-facing printing happen only in the CLI layer; the library takes ``rng``/seed
arguments and returns values.
"""

from __future__ import annotations

import typer

from myocollab.cli import (  # noqa: F401
    assembly,
    control,
    data,
    data_features,
    demo,
    force,
    rig,
    runtime,
    simulate,
    skill,
    sweep,
)

app = typer.Typer(
    name="myocollab",
    help="EMG-driven human-robot collaboration: data, force models, controllers, online loop.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    invoke_without_command=True,
)

app.add_typer(data.app, name="data", help="Check, convert, featurise and plot recordings.")
app.add_typer(simulate.app, name="simulate", help="Simulated participants.")
app.add_typer(force.app, name="force", help="Train, evaluate, compare and export force models.")
app.add_typer(skill.app, name="skill", help="Skill criteria from demonstrations (Eq. 11-16).")
app.add_typer(assembly.demos_app, name="demos", help="Leader-follower demonstrations.")
app.add_typer(control.app, name="control", help="Train collaborative controllers.")
app.add_typer(control.assembly_app, name="assembly", help="Compare controllers on the assembly task.")
app.add_typer(runtime.stream_app, name="stream", help="Publish simulated or recorded data into LSL.")
app.add_typer(runtime.app, name="runtime", help="Run, replay and inspect the online loop.")
app.add_typer(rig.app, name="rig", help="Write, show and check the rig (rates, limits, participant).")
app.command("demo")(demo.demo)
app.command("sweep")(sweep.sweep)


@app.callback()
def _root(
    ctx: typer.Context,
    version: bool = typer.Option(False, "--version", help="Print the version and exit."),
) -> None:
    if version:
        from myocollab import __version__

        typer.echo(__version__)
        raise typer.Exit(0)
    if ctx.invoked_subcommand is None:
        typer.echo(ctx.get_help())
        raise typer.Exit(0)


def main() -> None:
    """Console-script entry point."""
    app()
