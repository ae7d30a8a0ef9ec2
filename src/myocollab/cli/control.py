"""CLI commands: `myocollab control ...` and `myocollab assembly ...`."""

from __future__ import annotations

import typer

app = typer.Typer(no_args_is_help=True)
assembly_app = typer.Typer(no_args_is_help=True)
