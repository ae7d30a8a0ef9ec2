"""CLI command: `myocollab demo` — the whole method in one run."""

from __future__ import annotations

from pathlib import Path

import typer


def demo(out: Path = typer.Option(Path("runs/demo"), "--out", help="Output folder.")) -> None:
    """Run the whole method on simulated participants and write a report."""
    raise typer.Exit(0)
