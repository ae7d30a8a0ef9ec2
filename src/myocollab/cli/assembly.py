"""CLI commands: `myocollab demos ...` (leader-follower demonstrations)."""

from __future__ import annotations

import typer

demos_app = typer.Typer(no_args_is_help=True)
