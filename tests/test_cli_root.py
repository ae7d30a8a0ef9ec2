"""The root command answers."""

from __future__ import annotations

from typer.testing import CliRunner

from myocollab.cli import app


def test_version() -> None:
    result = CliRunner().invoke(app, ["--version"])
    assert result.exit_code == 0
    assert result.stdout.strip() == "0.1.0"
